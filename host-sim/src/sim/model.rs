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
        model.add_link(urdf, &tree, tree.root, None)?;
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

    /// Adds link `link` (and, recursively, its subtree). `into` is `(body, link frame in the
    /// body frame)` when the link is merged into an existing body through a fixed joint.
    fn add_link(
        &mut self,
        urdf: &Urdf,
        tree: &Tree,
        link: usize,
        into: Option<(usize, Pose)>,
    ) -> Result<(), UrdfError> {
        let (body, in_body) = match into {
            Some(b) => b,
            None => (self.new_body(&urdf.links[link].name), Pose::IDENTITY),
        };
        self.merge_link(urdf, link, body, in_body)?;
        for &j in &tree.children[link] {
            let joint = &urdf.joints[j];
            let child_in_parent = in_body * origin_pose(&joint.origin);
            let child = tree.link_index(&joint.child);
            match joint.kind {
                JointKind::Fixed => self.add_link(urdf, tree, child, Some((body, child_in_parent)))?,
                kind => {
                    let child_body = self.bodies.len();
                    self.add_joint(urdf, j, kind, body, child_body, child_in_parent)?;
                    self.add_link(urdf, tree, child, None)?;
                }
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

/// Parent/child structure of a URDF, checked.
struct Tree<'a> {
    urdf: &'a Urdf,
    /// Joints (indices into `urdf.joints`) whose parent is each link.
    children: Vec<Vec<usize>>,
    /// The link no joint has as child.
    root: usize,
}

impl<'a> Tree<'a> {
    fn new(urdf: &'a Urdf) -> Result<Self, UrdfError> {
        check_unique(urdf)?;
        let mut children = vec![Vec::new(); urdf.links.len()];
        let mut has_parent = vec![false; urdf.links.len()];
        for (j, joint) in urdf.joints.iter().enumerate() {
            let what = format!("joint '{}'", joint.name);
            let find = |name: &str| {
                let i = urdf.links.iter().position(|l| l.name == name);
                i.ok_or_else(|| urdf.invalid(joint.line, &what, format!("unknown link '{name}'")))
            };
            let (parent, child) = (find(&joint.parent)?, find(&joint.child)?);
            if has_parent[child] {
                return Err(urdf.invalid(joint.line, &what, "child link already has a parent"));
            }
            has_parent[child] = true;
            children[parent].push(j);
        }
        let roots: Vec<usize> = (0..urdf.links.len()).filter(|&i| !has_parent[i]).collect();
        let &[root] = roots.as_slice() else {
            let problem = format!("needs exactly one root link, has {}", roots.len());
            return Err(urdf.invalid(0, "robot", problem));
        };
        let tree = Tree { urdf, children, root };
        tree.check_reachable()?;
        Ok(tree)
    }

    fn link_index(&self, name: &str) -> usize {
        // Every joint's child was resolved in `new`, so the name is present.
        self.urdf.links.iter().position(|l| l.name == name).unwrap_or(0)
    }

    /// With one root and one parent per link, a link not reachable from the root is on a cycle.
    fn check_reachable(&self) -> Result<(), UrdfError> {
        let mut seen = vec![false; self.urdf.links.len()];
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            seen[l] = true;
            stack.extend(self.children[l].iter().map(|&j| self.link_index(&self.urdf.joints[j].child)));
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

fn check_unique(urdf: &Urdf) -> Result<(), UrdfError> {
    for (i, l) in urdf.links.iter().enumerate() {
        if urdf.links[..i].iter().any(|o| o.name == l.name) {
            return Err(urdf.invalid(l.line, &format!("link '{}'", l.name), "name repeats"));
        }
    }
    for (i, j) in urdf.joints.iter().enumerate() {
        if urdf.joints[..i].iter().any(|o| o.name == j.name) {
            return Err(urdf.invalid(j.line, &format!("joint '{}'", j.name), "name repeats"));
        }
    }
    Ok(())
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
