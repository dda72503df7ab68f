//! The robot as rigid bodies and revolute joints: a checked [`Urdf`] tree with every link
//! attached by a fixed joint merged into its parent (masses, inertias and collision shapes
//! combined), as RaiSim does. Frames and units: link frames of the URDF, metres, kilograms.

use rapier3d::dynamics::{GenericJoint, MassProperties};
use rapier3d::math::{Pose, Rotation, Vector};

use super::urdf::{Geometry, Inertial, JointKind, Origin, Urdf, UrdfError};

/// A collision shape in its body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeModel {
    /// The URDF shape (a cylinder's axis is its frame's z axis).
    pub geometry: Geometry,
    /// Shape frame in the body frame.
    pub pose: Pose,
}

/// One rigid body: a URDF link with its fixed children merged in.
#[derive(Clone, Debug)]
pub struct BodyModel {
    /// The link that owns the body (its frame is the body frame).
    pub name: String,
    /// Every URDF link in this body with its frame in the body frame (the owner first).
    pub links: Vec<(String, Pose)>,
    /// Combined mass properties in the body frame.
    pub mass: MassProperties,
    /// Combined collision shapes.
    pub shapes: Vec<ShapeModel>,
}

/// A revolute joint between two bodies. Its joint frame has the rotation axis as local x.
#[derive(Clone, Debug)]
pub struct JointModel {
    /// URDF joint name.
    pub name: String,
    /// Index of the parent body.
    pub parent: usize,
    /// Index of the child body.
    pub child: usize,
    /// Joint frame in the parent body frame at zero angle.
    pub frame_in_parent: Pose,
    /// Joint frame in the child body frame.
    pub frame_in_child: Pose,
    /// Position limits, rad, when the URDF has them.
    pub limits: Option<[f32; 2]>,
}

/// Bodies (root first, every parent before its children) and the joints between them.
#[derive(Clone, Debug)]
pub struct RobotModel {
    /// Rigid bodies; index 0 is the root.
    pub bodies: Vec<BodyModel>,
    /// Revolute joints, parents before children.
    pub joints: Vec<JointModel>,
}

impl RobotModel {
    /// Checks the tree of `urdf` (unique names, known links, one root, every link reachable,
    /// valid masses and shapes) and merges fixed links into their parents.
    pub fn build(urdf: &Urdf) -> Result<Self, UrdfError> {
        let tree = Tree::new(urdf)?;
        let mut model = RobotModel { bodies: Vec::new(), joints: Vec::new() };
        model.add_tree(urdf, &tree)?;
        for (i, body) in model.bodies.iter().enumerate() {
            if body.mass.mass() <= 0.0 {
                return Err(urdf.invalid(0, &format!("body '{}'", body.name), "has no mass"));
            }
            debug_assert!(i == 0 || model.joints.iter().any(|j| j.child == i));
        }
        Ok(model)
    }

    /// Index of the body that contains URDF link `name`.
    pub fn body_of_link(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.links.iter().any(|(l, _)| l == name))
    }

    /// Index of the joint called `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Adds every link from the root down, depth first, each link's children in file order:
    /// a link attached by a fixed joint is merged into its parent's body, one attached by a
    /// revolute joint starts a body of its own. Iterative (an explicit stack), so a deep
    /// chain cannot overflow the call stack; each link and joint is visited once.
    fn add_tree(&mut self, urdf: &Urdf, tree: &Tree) -> Result<(), UrdfError> {
        let mut stack = vec![Pending::Root];
        while let Some(pending) = stack.pop() {
            let (link, body, in_body) = match pending {
                Pending::Root => (tree.root, self.new_body(&urdf.links[tree.root].name), Pose::IDENTITY),
                Pending::Merged { link, body, in_body } => (link, body, in_body),
                Pending::Jointed { link, joint, kind, parent, child_in_parent } => {
                    let child_body = self.bodies.len();
                    self.add_joint(urdf, joint, kind, parent, child_body, child_in_parent)?;
                    (link, self.new_body(&urdf.links[link].name), Pose::IDENTITY)
                }
            };
            self.merge_link(urdf, link, body, in_body)?;
            // Reversed onto the stack, so that children are taken in file order.
            for &j in tree.children[link].iter().rev() {
                let joint = &urdf.joints[j];
                let child_in_parent = in_body * origin_pose(&joint.origin);
                let child = tree.child_of[j];
                stack.push(match joint.kind {
                    JointKind::Fixed => Pending::Merged { link: child, body, in_body: child_in_parent },
                    kind => Pending::Jointed { link: child, joint: j, kind, parent: body, child_in_parent },
                });
            }
        }
        Ok(())
    }

    fn new_body(&mut self, name: &str) -> usize {
        self.bodies.push(BodyModel {
            name: name.to_string(),
            links: Vec::new(),
            mass: MassProperties::default(),
            shapes: Vec::new(),
        });
        self.bodies.len() - 1
    }

    /// Adds link `link`'s mass and shapes, placed at `in_body`, to body `body`.
    fn merge_link(&mut self, urdf: &Urdf, link: usize, body: usize, in_body: Pose) -> Result<(), UrdfError> {
        let l = &urdf.links[link];
        let what = format!("link '{}'", l.name);
        let b = &mut self.bodies[body];
        b.links.push((l.name.clone(), in_body));
        if let Some(inertial) = &l.inertial {
            b.mass += link_mass(urdf, l.line, &what, inertial)?.transform_by(&in_body);
        }
        for c in &l.collisions {
            check_geometry(urdf, l.line, &what, &c.geometry)?;
            b.shapes.push(ShapeModel { geometry: c.geometry, pose: in_body * origin_pose(&c.origin) });
        }
        Ok(())
    }

    fn add_joint(
        &mut self,
        urdf: &Urdf,
        j: usize,
        kind: JointKind,
        parent: usize,
        child: usize,
        child_in_parent: Pose,
    ) -> Result<(), UrdfError> {
        let joint = &urdf.joints[j];
        let what = format!("joint '{}'", joint.name);
        let axis = Vector::from_array(joint.axis);
        let length = axis.length();
        if length.is_nan() || length <= 1e-6 {
            return Err(urdf.invalid(joint.line, &what, "axis has zero length"));
        }
        let limits = match kind {
            JointKind::Revolute { lower, upper } if lower > upper => {
                return Err(urdf.invalid(joint.line, &what, "limit lower > upper"));
            }
            JointKind::Revolute { lower, upper } => Some([lower, upper]),
            _ => None,
        };
        let basis = Pose::from_rotation(GenericJoint::complete_ang_frame(axis / length));
        self.joints.push(JointModel {
            name: joint.name.clone(),
            parent,
            child,
            frame_in_parent: child_in_parent * basis,
            frame_in_child: basis,
            limits,
        });
        Ok(())
    }
}

/// A link [`RobotModel::add_tree`] has still to place.
enum Pending {
    /// The root link: the first body.
    Root,
    /// A link merged into `body` (a fixed joint), its frame at `in_body` in the body frame.
    Merged { link: usize, body: usize, in_body: Pose },
    /// A link that starts a body of its own, attached to body `parent` by revolute joint
    /// `joint` whose child frame is `child_in_parent` in the parent body's frame.
    Jointed { link: usize, joint: usize, kind: JointKind, parent: usize, child_in_parent: Pose },
}

/// Parent/child structure of a URDF, checked.
struct Tree<'a> {
    urdf: &'a Urdf,
    /// Joints (indices into `urdf.joints`) whose parent is each link.
    children: Vec<Vec<usize>>,
    /// Each joint's child link (index into `urdf.links`).
    child_of: Vec<usize>,
    /// The link no joint has as child.
    root: usize,
}

impl<'a> Tree<'a> {
    fn new(urdf: &'a Urdf) -> Result<Self, UrdfError> {
        let index = check_unique(urdf)?;
        let mut children = vec![Vec::new(); urdf.links.len()];
        let mut child_of = Vec::with_capacity(urdf.joints.len());
        let mut has_parent = vec![false; urdf.links.len()];
        for (j, joint) in urdf.joints.iter().enumerate() {
            let what = format!("joint '{}'", joint.name);
            let find = |name: &str| {
                let i = index.get(name).copied();
                i.ok_or_else(|| urdf.invalid(joint.line, &what, format!("unknown link '{name}'")))
            };
            let (parent, child) = (find(&joint.parent)?, find(&joint.child)?);
            if has_parent[child] {
                return Err(urdf.invalid(joint.line, &what, "child link already has a parent"));
            }
            has_parent[child] = true;
            children[parent].push(j);
            child_of.push(child);
        }
        let roots: Vec<usize> = (0..urdf.links.len()).filter(|&i| !has_parent[i]).collect();
        let &[root] = roots.as_slice() else {
            let problem = format!("needs exactly one root link, has {}", roots.len());
            return Err(urdf.invalid(0, "robot", problem));
        };
        let tree = Tree { urdf, children, child_of, root };
        tree.check_reachable()?;
        Ok(tree)
    }

    /// With one root and one parent per link, a link not reachable from the root is on a cycle.
    fn check_reachable(&self) -> Result<(), UrdfError> {
        let mut seen = vec![false; self.urdf.links.len()];
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            seen[l] = true;
            stack.extend(self.children[l].iter().map(|&j| self.child_of[j]));
        }
        match seen.iter().position(|s| !s) {
            None => Ok(()),
            Some(l) => {
                let link = &self.urdf.links[l];
                Err(self.urdf.invalid(link.line, &format!("link '{}'", link.name), "is on a joint cycle"))
            }
        }
    }
}

/// Checks that link names and joint names do not repeat (the first repeat in file order is
/// named); returns each link's index by name.
fn check_unique(urdf: &Urdf) -> Result<std::collections::HashMap<&str, usize>, UrdfError> {
    let mut links = std::collections::HashMap::with_capacity(urdf.links.len());
    for (i, l) in urdf.links.iter().enumerate() {
        if links.insert(l.name.as_str(), i).is_some() {
            return Err(urdf.invalid(l.line, &format!("link '{}'", l.name), "name repeats"));
        }
    }
    let mut joints = std::collections::HashSet::with_capacity(urdf.joints.len());
    for j in &urdf.joints {
        if !joints.insert(j.name.as_str()) {
            return Err(urdf.invalid(j.line, &format!("joint '{}'", j.name), "name repeats"));
        }
    }
    Ok(links)
}

/// A URDF `<origin>` as a pose: rotation Rz(yaw) Ry(pitch) Rx(roll).
pub fn origin_pose(o: &Origin) -> Pose {
    let [roll, pitch, yaw] = o.rpy;
    let rotation = Rotation::from_euler(glam_euler_zyx(), yaw, pitch, roll);
    Pose::from_parts(Vector::from_array(o.xyz), rotation)
}

fn glam_euler_zyx() -> rapier3d::glamx::EulerRot {
    rapier3d::glamx::EulerRot::ZYX
}

/// A link's `<inertial>` as mass properties in the link frame, after checking that the mass
/// is positive and the inertia tensor positive definite.
fn link_mass(urdf: &Urdf, line: u32, what: &str, i: &Inertial) -> Result<MassProperties, UrdfError> {
    if i.mass.is_nan() || i.mass <= 0.0 {
        return Err(urdf.invalid(line, what, format!("mass {} must be > 0 kg", i.mass)));
    }
    let [ixx, ixy, ixz, iyy, iyz, izz] = i.inertia.map(f64::from);
    let minor2 = ixx * iyy - ixy * ixy;
    let det = ixx * (iyy * izz - iyz * iyz) - ixy * (ixy * izz - iyz * ixz) + ixz * (ixy * iyz - iyy * ixz);
    if !(ixx > 0.0 && minor2 > 0.0 && det > 0.0) {
        return Err(urdf.invalid(line, what, "inertia tensor is not positive definite"));
    }
    let frame = origin_pose(&i.origin);
    let [ixx, ixy, ixz, iyy, iyz, izz] = i.inertia;
    let tensor = rapier3d::math::Matrix::from_cols_array(&[ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz]);
    let r = rapier3d::math::Matrix::from_quat(frame.rotation);
    Ok(MassProperties::with_inertia_matrix(frame.translation, i.mass, r * tensor * r.transpose()))
}

fn check_geometry(urdf: &Urdf, line: u32, what: &str, g: &Geometry) -> Result<(), UrdfError> {
    let sizes: &[f32] = match g {
        Geometry::Box { size } => size,
        Geometry::Cylinder { radius, length } => &[*radius, *length],
        Geometry::Sphere { radius } => &[*radius],
    };
    if sizes.iter().all(|&s| s > 0.0) {
        Ok(())
    } else {
        Err(urdf.invalid(line, what, "collision shape sizes must be > 0 m"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::urdf::{MAX_JOINTS, MAX_LINKS};

    const INERTIAL: &str = "<inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial>";

    /// A URDF of `links` links: a chain (each link the child of the one before) or a star
    /// (every link a child of the root), every joint of type `kind`.
    fn urdf(links: usize, chain: bool, kind: &str) -> String {
        let mut t = String::from("<robot name=\"r\">\n");
        for i in 0..links {
            t += &format!("<link name=\"l{i}\">{INERTIAL}</link>\n");
        }
        for i in 1..links {
            let parent = if chain { i - 1 } else { 0 };
            let limit = if kind == "revolute" { "<limit lower=\"-1\" upper=\"1\"/>" } else { "" };
            t += &format!(
                "<joint name=\"j{i}\" type=\"{kind}\"><parent link=\"l{parent}\"/><child link=\"l{i}\"/>{limit}</joint>\n"
            );
        }
        t + "</robot>\n"
    }

    fn build(text: &str) -> Result<RobotModel, UrdfError> {
        RobotModel::build(&Urdf::parse(text, std::path::Path::new("r.urdf"))?)
    }

    #[test]
    fn a_chain_of_4000_fixed_joints_is_refused_by_count_not_by_the_stack() {
        let e = build(&urdf(4000, true, "fixed")).unwrap_err().to_string();
        assert!(e.contains("4000 <link> elements") && e.contains(&format!("{MAX_LINKS}")), "{e}");
        let many_joints = urdf(MAX_JOINTS + 2, false, "fixed");
        assert!(build(&many_joints).unwrap_err().to_string().contains("<link> elements"));
    }

    #[test]
    fn the_largest_chains_and_stars_build_in_one_pass() {
        // Deep: all links merged into one body (fixed), or one body per link (revolute).
        let fixed = build(&urdf(MAX_LINKS, true, "fixed")).unwrap();
        assert_eq!((fixed.bodies.len(), fixed.joints.len(), fixed.bodies[0].links.len()), (1, 0, MAX_LINKS));
        let deep = build(&urdf(MAX_LINKS, true, "revolute")).unwrap();
        assert_eq!((deep.bodies.len(), deep.joints.len()), (MAX_LINKS, MAX_LINKS - 1));
        assert!(deep.joints.iter().enumerate().all(|(k, j)| j.parent == k && j.child == k + 1));
        // Wide: the root's children in file order.
        let wide = build(&urdf(MAX_LINKS, false, "revolute")).unwrap();
        assert!(wide.joints.iter().enumerate().all(|(k, j)| j.parent == 0 && j.child == k + 1));
        assert_eq!(wide.bodies[7].name, "l7");
    }

    #[test]
    fn bodies_and_joints_keep_depth_first_file_order() {
        // l0 -(rev)- l1 -(fixed)- l2 -(rev)- l3, and l0 -(rev)- l4: bodies l0, l1(+l2), l3, l4.
        let text = format!(
            "<robot name=\"r\">{}\
             <joint name=\"a\" type=\"continuous\"><parent link=\"l0\"/><child link=\"l1\"/></joint>\
             <joint name=\"b\" type=\"fixed\"><parent link=\"l1\"/><child link=\"l2\"/></joint>\
             <joint name=\"c\" type=\"continuous\"><parent link=\"l2\"/><child link=\"l3\"/></joint>\
             <joint name=\"d\" type=\"continuous\"><parent link=\"l0\"/><child link=\"l4\"/></joint></robot>",
            (0..5).map(|i| format!("<link name=\"l{i}\">{INERTIAL}</link>")).collect::<String>()
        );
        let m = build(&text).unwrap();
        let names: Vec<&str> = m.bodies.iter().map(|b| b.name.as_str()).collect();
        assert_eq!(names, ["l0", "l1", "l3", "l4"]);
        assert_eq!(m.bodies[1].links.iter().map(|(l, _)| l.as_str()).collect::<Vec<_>>(), ["l1", "l2"]);
        let joints: Vec<(&str, usize, usize)> =
            m.joints.iter().map(|j| (j.name.as_str(), j.parent, j.child)).collect();
        assert_eq!(joints, [("a", 0, 1), ("c", 1, 2), ("d", 0, 3)]);
    }
}
