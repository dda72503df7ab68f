//! A small URDF reader for the subset the robots use: links with `<inertial>` and primitive
//! `<collision>` shapes (box, cylinder, sphere), and revolute, continuous and fixed joints.
//! `<visual>` elements and any other element are ignored.
//!
//! Why not `rapier3d-urdf` 0.36.1: it turns every fixed joint into a separate body held by a
//! fixed impulse joint (ANYmal would be 21 bodies and 20 joints instead of 13 and 12, and each
//! extra joint costs solver time and drifts), it drops the rotation of `<inertial><origin>`,
//! and it indexes its link-name map with `[]`, so a joint naming a missing link panics. Here
//! the reader only reads; [`super::model`] merges fixed links into their parents (as RaiSim
//! does), and every malformed input is a [`UrdfError`] naming the file, element and line.
//!
//! Units are the URDF's: metres, kilograms, kg m^2, radians.

use std::path::{Path, PathBuf};

use roxmltree::Node;

/// A rigid transform read from `<origin xyz=".." rpy=".."/>`: translation in metres and
/// fixed-axis roll-pitch-yaw in radians (rotation = Rz(yaw) Ry(pitch) Rx(roll)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Origin {
    /// Translation, m.
    pub xyz: [f32; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f32; 3],
}

/// `<inertial>`: mass, centre of mass and inertia tensor about the centre of mass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// Frame of the centre of mass (and of the inertia tensor) in the link frame.
    pub origin: Origin,
    /// Mass, kg.
    pub mass: f32,
    /// Inertia tensor about the centre of mass, kg m^2: ixx, ixy, ixz, iyy, iyz, izz.
    pub inertia: [f32; 6],
}

/// A primitive collision shape, in its `<collision><origin>` frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Geometry {
    /// Box with full side lengths along x, y, z, m.
    Box {
        /// Side lengths, m.
        size: [f32; 3],
    },
    /// Cylinder along the local z axis.
    Cylinder {
        /// Radius, m.
        radius: f32,
        /// Full length, m.
        length: f32,
    },
    /// Sphere.
    Sphere {
        /// Radius, m.
        radius: f32,
    },
}

/// `<collision>`: a shape placed in the link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collision {
    /// Shape frame in the link frame.
    pub origin: Origin,
    /// The shape.
    pub geometry: Geometry,
}

/// `<link>`.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// 1-based line of the `<link>` element.
    pub line: u32,
    /// Mass properties; `None` for a massless link (allowed only if merged into a parent).
    pub inertial: Option<Inertial>,
    /// Collision shapes.
    pub collisions: Vec<Collision>,
}

/// The joint types this reader accepts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// Rigid attachment: the child is merged into the parent body.
    Fixed,
    /// Revolute joint with position limits, rad.
    Revolute {
        /// Lower limit, rad.
        lower: f32,
        /// Upper limit, rad.
        upper: f32,
    },
    /// Revolute joint without position limits.
    Continuous,
}

/// `<joint>`.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// 1-based line of the `<joint>` element.
    pub line: u32,
    /// Joint type.
    pub kind: JointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name.
    pub child: String,
    /// Child link frame in the parent link frame at zero joint angle.
    pub origin: Origin,
    /// Rotation axis in the child (= joint) frame, unit length; unused for fixed joints.
    pub axis: [f32; 3],
    /// `<limit effort>`, N m (informational: the torque limits come from `robot.toml`).
    pub effort: Option<f32>,
    /// `<limit velocity>`, rad/s (informational).
    pub velocity: Option<f32>,
}

/// A parsed URDF file.
#[derive(Clone, Debug, PartialEq)]
pub struct Urdf {
    /// The file it was read from (for error messages).
    pub source: PathBuf,
    /// `<robot name>`.
    pub name: String,
    /// Links in file order.
    pub links: Vec<Link>,
    /// Joints in file order.
    pub joints: Vec<Joint>,
}

/// Why a URDF could not be used.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("{file}: not valid XML: {message}")]
    Xml {
        /// The file.
        file: PathBuf,
        /// The XML parser's message (with line and column).
        message: String,
    },
    /// An element or attribute is missing or malformed, or the tree is inconsistent.
    #[error("{file}:{line}: {element}: {problem}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// 1-based line of the offending element (0 when not tied to one element).
        line: u32,
        /// The element, e.g. `link 'LF_HIP' / inertial / mass`.
        element: String,
        /// What is wrong.
        problem: String,
    },
}

impl Urdf {
    /// Reads and parses a URDF file.
    pub fn load(path: &Path) -> Result<Self, UrdfError> {
        let text = crate::image_io::read_text(path)
            .map_err(|source| UrdfError::Read { file: path.to_path_buf(), source })?;
        Self::parse(&text, path)
    }

    /// Parses URDF text; `file` names the source in errors. At most [`MAX_LINKS`] links and
    /// [`MAX_JOINTS`] joints; the time is linear in the text's length.
    pub fn parse(text: &str, file: &Path) -> Result<Self, UrdfError> {
        let doc = roxmltree::Document::parse(text)
            .map_err(|e| UrdfError::Xml { file: file.to_path_buf(), message: e.to_string() })?;
        let line_starts = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
        let reader = Reader { file, line_starts };
        reader.robot(doc.root_element())
    }

    /// The link called `name`.
    pub fn link(&self, name: &str) -> Option<&Link> {
        self.links.iter().find(|l| l.name == name)
    }

    /// The joint called `name`.
    pub fn joint(&self, name: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// An [`UrdfError::Invalid`] for this file.
    pub fn invalid(&self, line: u32, element: &str, problem: impl Into<String>) -> UrdfError {
        UrdfError::Invalid {
            file: self.source.clone(),
            line,
            element: element.to_string(),
            problem: problem.into(),
        }
    }
}

/// Most `<link>` elements a URDF may have (the robots have about 20).
pub const MAX_LINKS: usize = 1000;

/// Most `<joint>` elements a URDF may have.
pub const MAX_JOINTS: usize = 1000;

/// Walks one parsed document, turning elements into typed values.
struct Reader<'a> {
    file: &'a Path,
    /// Byte offset of each line's start (line 1 first).
    line_starts: Vec<usize>,
}

impl Reader<'_> {
    /// The 1-based line of `node`'s start (a binary search: every lookup is logarithmic).
    fn line(&self, node: Node) -> u32 {
        let at = node.range().start;
        u32::try_from(self.line_starts.partition_point(|&s| s <= at)).unwrap_or(u32::MAX)
    }

    fn error(&self, node: Node, element: &str, problem: impl Into<String>) -> UrdfError {
        UrdfError::Invalid {
            file: self.file.to_path_buf(),
            line: self.line(node),
            element: element.to_string(),
            problem: problem.into(),
        }
    }

    fn robot(&self, root: Node) -> Result<Urdf, UrdfError> {
        if !root.has_tag_name("robot") {
            return Err(self.error(root, "root element", "must be <robot>"));
        }
        let name = self.attr(root, "robot", "name")?.to_string();
        let count = |tag: &str| root.children().filter(|n| n.has_tag_name(tag)).count();
        for (tag, n, max) in [("link", count("link"), MAX_LINKS), ("joint", count("joint"), MAX_JOINTS)] {
            if n > max {
                return Err(self.error(
                    root,
                    "robot",
                    format!("has {n} <{tag}> elements, more than the {max} read"),
                ));
            }
        }
        let mut links = Vec::new();
        let mut joints = Vec::new();
        for node in root.children().filter(Node::is_element) {
            match node.tag_name().name() {
                "link" => links.push(self.link(node)?),
                "joint" => joints.push(self.joint(node)?),
                _ => {}
            }
        }
        Ok(Urdf { source: self.file.to_path_buf(), name, links, joints })
    }

    fn link(&self, node: Node) -> Result<Link, UrdfError> {
        let name = self.attr(node, "link", "name")?.to_string();
        let what = format!("link '{name}'");
        let inertial = match child(node, "inertial") {
            Some(n) => Some(self.inertial(n, &format!("{what} / inertial"))?),
            None => None,
        };
        let collisions = node
            .children()
            .filter(|n| n.has_tag_name("collision"))
            .map(|n| self.collision(n, &format!("{what} / collision")))
            .collect::<Result<_, _>>()?;
        Ok(Link { line: self.line(node), name, inertial, collisions })
    }

    fn inertial(&self, node: Node, what: &str) -> Result<Inertial, UrdfError> {
        let origin = self.origin(node, what)?;
        let mass_node = self.child(node, "mass", what)?;
        let mass = self.number(mass_node, &format!("{what} / mass"), "value")?;
        let i_node = self.child(node, "inertia", what)?;
        let i_what = format!("{what} / inertia");
        let mut inertia = [0.0; 6];
        for (slot, key) in inertia.iter_mut().zip(["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]) {
            *slot = self.number(i_node, &i_what, key)?;
        }
        Ok(Inertial { origin, mass, inertia })
    }

    fn collision(&self, node: Node, what: &str) -> Result<Collision, UrdfError> {
        let origin = self.origin(node, what)?;
        let g = self.child(node, "geometry", what)?;
        let shape =
            g.children().find(Node::is_element).ok_or_else(|| self.error(g, what, "empty <geometry>"))?;
        let g_what = format!("{what} / geometry / {}", shape.tag_name().name());
        let geometry = match shape.tag_name().name() {
            "box" => Geometry::Box { size: self.vector(shape, &g_what, "size", None)? },
            "cylinder" => Geometry::Cylinder {
                radius: self.number(shape, &g_what, "radius")?,
                length: self.number(shape, &g_what, "length")?,
            },
            "sphere" => Geometry::Sphere { radius: self.number(shape, &g_what, "radius")? },
            other => {
                let problem = format!("unsupported shape <{other}> (box, cylinder, sphere only)");
                return Err(self.error(shape, what, problem));
            }
        };
        Ok(Collision { origin, geometry })
    }

    fn joint(&self, node: Node) -> Result<Joint, UrdfError> {
        let name = self.attr(node, "joint", "name")?.to_string();
        let what = format!("joint '{name}'");
        let kind_text = self.attr(node, &what, "type")?;
        let limit = child(node, "limit");
        let l_what = format!("{what} / limit");
        let kind = match kind_text {
            "fixed" => JointKind::Fixed,
            "continuous" => JointKind::Continuous,
            "revolute" => {
                let l = limit.ok_or_else(|| self.error(node, &what, "revolute needs <limit>"))?;
                JointKind::Revolute {
                    lower: self.number(l, &l_what, "lower")?,
                    upper: self.number(l, &l_what, "upper")?,
                }
            }
            other => return Err(self.error(node, &what, format!("unsupported type '{other}'"))),
        };
        let link_of = |tag: &str| -> Result<String, UrdfError> {
            let n = self.child(node, tag, &what)?;
            Ok(self.attr(n, &format!("{what} / {tag}"), "link")?.to_string())
        };
        let axis = match child(node, "axis") {
            Some(a) => self.vector(a, &format!("{what} / axis"), "xyz", None)?,
            None => [1.0, 0.0, 0.0],
        };
        let optional = |key: &str| match limit {
            Some(l) if l.has_attribute(key) => self.number(l, &l_what, key).map(Some),
            _ => Ok(None),
        };
        Ok(Joint {
            line: self.line(node),
            kind,
            parent: link_of("parent")?,
            child: link_of("child")?,
            origin: self.origin(node, &what)?,
            axis,
            effort: optional("effort")?,
            velocity: optional("velocity")?,
            name,
        })
    }

    /// The `<origin>` child of `node`, identity when absent.
    fn origin(&self, node: Node, what: &str) -> Result<Origin, UrdfError> {
        let Some(o) = child(node, "origin") else {
            return Ok(Origin::default());
        };
        let o_what = format!("{what} / origin");
        Ok(Origin {
            xyz: self.vector(o, &o_what, "xyz", Some([0.0; 3]))?,
            rpy: self.vector(o, &o_what, "rpy", Some([0.0; 3]))?,
        })
    }

    fn child<'n, 'i>(&self, node: Node<'n, 'i>, tag: &str, what: &str) -> Result<Node<'n, 'i>, UrdfError> {
        child(node, tag).ok_or_else(|| self.error(node, what, format!("missing <{tag}>")))
    }

    fn attr<'n, 'i: 'n>(&self, node: Node<'n, 'i>, what: &str, key: &str) -> Result<&'n str, UrdfError> {
        node.attribute(key).ok_or_else(|| self.error(node, what, format!("missing attribute '{key}'")))
    }

    /// A finite number attribute.
    fn number(&self, node: Node, what: &str, key: &str) -> Result<f32, UrdfError> {
        let text = self.attr(node, what, key)?;
        parse_finite(text)
            .ok_or_else(|| self.error(node, what, format!("'{key}': '{text}' is not a finite number")))
    }

    /// Three finite numbers separated by whitespace; `default` when the attribute is absent.
    fn vector(
        &self,
        node: Node,
        what: &str,
        key: &str,
        default: Option<[f32; 3]>,
    ) -> Result<[f32; 3], UrdfError> {
        let text = match (node.attribute(key), default) {
            (Some(t), _) => t,
            (None, Some(d)) => return Ok(d),
            (None, None) => return Err(self.error(node, what, format!("missing attribute '{key}'"))),
        };
        let values: Option<Vec<f32>> = text.split_whitespace().map(parse_finite).collect();
        match values.as_deref() {
            Some(&[x, y, z]) => Ok([x, y, z]),
            _ => Err(self.error(node, what, format!("'{key}': '{text}' is not 3 finite numbers"))),
        }
    }
}

/// The first child element of `node` with tag `tag`.
fn child<'n, 'i>(node: Node<'n, 'i>, tag: &str) -> Option<Node<'n, 'i>> {
    node.children().find(|n| n.has_tag_name(tag))
}

fn parse_finite(text: &str) -> Option<f32> {
    text.trim().parse::<f32>().ok().filter(|v| v.is_finite())
}
