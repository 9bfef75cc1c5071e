//! The A1 model: links, joints and collision primitives read from the project's URDF.
//!
//! The model file (`rust/core/assets/a1.urdf`) is the reference A1 description with
//! its fixed-joint links folded into their parents by `tools/fold_urdf.py`: 13 links and 12
//! revolute joints. The loader accepts that shape of URDF and nothing more exotic: revolute
//! joints without origin rotation, boxes, cylinders and spheres.
//!
//! Every number is checked before anything is built from it ([`Model::validate`]); a model
//! file that breaks a rule is an [`Error::Model`] naming the link or joint, the rule and the
//! value read. docs/robustness.md lists the rules.

use crate::error::{Error, Result};
use crate::kinematics::{Leg, LegGeometry, LinkMass, MassModel};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// The model file, compiled in so the core needs no file system (the Python package exposes
/// it as `_native.MODEL_URDF`).
pub const A1_URDF: &str = include_str!("../assets/a1.urdf");

/// Joint names in the order every array of 12 uses: FR, FL, RR, RL × (hip, thigh, calf).
pub const JOINT_NAMES: [&str; 12] = [
    "FR_hip_joint",
    "FR_upper_joint",
    "FR_lower_joint",
    "FL_hip_joint",
    "FL_upper_joint",
    "FL_lower_joint",
    "RR_hip_joint",
    "RR_upper_joint",
    "RR_lower_joint",
    "RL_hip_joint",
    "RL_upper_joint",
    "RL_lower_joint",
];

/// A collision primitive in its link's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Geometry {
    /// Box with full side lengths.
    Box { size: Vector3<f64> },
    /// Cylinder along its local z axis.
    Cylinder { radius: f64, length: f64 },
    /// Sphere.
    Sphere { radius: f64 },
}

/// One collision primitive: geometry and its pose in the link frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// Offset of the primitive's centre from the link origin.
    pub xyz: Vector3<f64>,
    /// Orientation of the primitive in the link frame.
    pub rotation: Rotation3<f64>,
    /// Shape and size.
    pub geometry: Geometry,
}

/// Mass properties of a link, in the link frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inertial {
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, link axes.
    pub inertia: Matrix3<f64>,
}

/// A rigid link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Link {
    /// URDF link name.
    pub name: String,
    /// Mass properties.
    pub inertial: Inertial,
    /// Collision primitives.
    pub collisions: Vec<Collision>,
}

/// A revolute joint between two links.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Index of the parent link in [`Model::links`].
    pub parent: usize,
    /// Index of the child link in [`Model::links`].
    pub child: usize,
    /// Joint origin in the parent link frame (the child frame sits there at zero angle).
    pub origin: Vector3<f64>,
    /// Unit rotation axis, child frame.
    pub axis: Vector3<f64>,
    /// Lower position limit, rad.
    pub lower: f64,
    /// Upper position limit, rad.
    pub upper: f64,
    /// Torque limit, N·m.
    pub effort: f64,
    /// Velocity limit, rad/s.
    pub velocity: f64,
}

/// The robot: links (the trunk first) and the 12 joints in [`JOINT_NAMES`] order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// Robot name from the URDF.
    pub name: String,
    /// Links; index 0 is the root (the trunk).
    pub links: Vec<Link>,
    /// Joints in [`JOINT_NAMES`] order.
    pub joints: Vec<Joint>,
}

fn model_err(msg: impl Into<String>) -> Error {
    Error::Model(msg.into())
}

/// Link masses accepted, kg: a gram to a tonne.
pub const MASS_RANGE: (f64, f64) = (1e-3, 1e3);
/// Principal moments of inertia accepted, kg·m².
pub const INERTIA_RANGE: (f64, f64) = (1e-8, 1e3);
/// Collision sizes (box sides, radii, cylinder lengths) accepted, m.
pub const SIZE_RANGE: (f64, f64) = (1e-4, 10.0);
/// Largest offset (joint origin, centre of mass, collision origin) accepted, m.
pub const MAX_OFFSET: f64 = 10.0;
/// Largest joint torque limit accepted, N·m.
pub const MAX_EFFORT: f64 = 1e4;
/// Largest joint velocity limit accepted, rad/s.
pub const MAX_VELOCITY: f64 = 1e4;
/// How far a joint axis may be from unit length and still be normalised.
pub const AXIS_TOLERANCE: f64 = 1e-3;

/// A number printed short for an error message: six significant digits at most.
pub(crate) fn short(v: f64) -> String {
    let s = format!("{v}");
    if s.len() <= 12 {
        s
    } else {
        format!("{v:.5e}")
    }
}

fn short3(v: &Vector3<f64>) -> String {
    format!("({}, {}, {})", short(v.x), short(v.y), short(v.z))
}

fn parse_floats<const N: usize>(node: roxmltree::Node, attr: &str, default: [f64; N]) -> Result<[f64; N]> {
    let Some(text) = node.attribute(attr) else {
        return Ok(default);
    };
    let values: Vec<f64> = text
        .split_whitespace()
        .map(|v| v.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| model_err(format!("<{}> {attr}=\"{text}\": {e}", node.tag_name().name())))?;
    if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
        return Err(model_err(format!(
            "<{}> {attr}: expected finite numbers, got {} in \"{text}\"",
            node.tag_name().name(),
            short(*bad)
        )));
    }
    values.try_into().map_err(|v: Vec<f64>| {
        model_err(format!(
            "<{}> {attr}: expected {N} numbers, got {}",
            node.tag_name().name(),
            v.len()
        ))
    })
}

fn parse_scalar(node: roxmltree::Node, attr: &str) -> Result<f64> {
    if node.attribute(attr).is_none() {
        return Err(model_err(format!(
            "<{}> needs a finite {attr}, got none",
            node.tag_name().name()
        )));
    }
    let [v] = parse_floats::<1>(node, attr, [f64::NAN])?;
    Ok(v)
}

fn child<'a, 'input>(node: roxmltree::Node<'a, 'input>, tag: &str) -> Option<roxmltree::Node<'a, 'input>> {
    node.children().find(|c| c.has_tag_name(tag))
}

fn required<'a, 'input>(node: roxmltree::Node<'a, 'input>, tag: &str) -> Result<roxmltree::Node<'a, 'input>> {
    child(node, tag).ok_or_else(|| {
        model_err(format!(
            "<{} name=\"{}\"> has no <{tag}>",
            node.tag_name().name(),
            node.attribute("name").unwrap_or("?")
        ))
    })
}

fn rpy_rotation(rpy: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

fn parse_link(node: roxmltree::Node) -> Result<Link> {
    let name = match node.attribute("name") {
        Some(n) if !n.is_empty() => n.to_string(),
        _ => return Err(model_err("<link> without a name: expected name=\"...\"")),
    };
    let inertial = required(node, "inertial")?;
    let mass = parse_scalar(required(inertial, "mass")?, "value")?;
    let (com, rot) = match child(inertial, "origin") {
        Some(o) => (
            parse_floats(o, "xyz", [0.0; 3])?,
            rpy_rotation(parse_floats(o, "rpy", [0.0; 3])?),
        ),
        None => ([0.0; 3], Rotation3::identity()),
    };
    let i = required(inertial, "inertia")?;
    let [ixx, ixy, ixz, iyy, iyz, izz] = ["ixx", "ixy", "ixz", "iyy", "iyz", "izz"]
        .map(|a| parse_scalar(i, a))
        .into_iter()
        .collect::<Result<Vec<_>>>()?
        .try_into()
        .map_err(|_| model_err(format!("link {name}: expected six inertia values")))?;
    let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
    let inertia = rot.matrix() * tensor * rot.matrix().transpose();

    let mut collisions = Vec::new();
    for col in node.children().filter(|c| c.has_tag_name("collision")) {
        let (xyz, rpy) = match child(col, "origin") {
            Some(o) => (
                parse_floats(o, "xyz", [0.0; 3])?,
                parse_floats(o, "rpy", [0.0; 3])?,
            ),
            None => ([0.0; 3], [0.0; 3]),
        };
        let geometry = required(col, "geometry")?;
        let shape = geometry
            .children()
            .find(|c| c.is_element())
            .ok_or_else(|| model_err(format!("link {name}: empty <geometry>")))?;
        let geometry = match shape.tag_name().name() {
            "box" => Geometry::Box {
                size: Vector3::from(parse_floats(shape, "size", [f64::NAN; 3])?),
            },
            "cylinder" => Geometry::Cylinder {
                radius: parse_scalar(shape, "radius")?,
                length: parse_scalar(shape, "length")?,
            },
            "sphere" => Geometry::Sphere {
                radius: parse_scalar(shape, "radius")?,
            },
            other => {
                return Err(model_err(format!(
                    "link {name}: expected box, cylinder or sphere geometry, got <{other}>"
                )))
            }
        };
        collisions.push(Collision {
            xyz: Vector3::from(xyz),
            rotation: rpy_rotation(rpy),
            geometry,
        });
    }
    Ok(Link {
        name,
        inertial: Inertial {
            mass,
            com: Vector3::from(com),
            inertia,
        },
        collisions,
    })
}

impl Model {
    /// Parses a URDF of the shape described in the module docs.
    pub fn from_urdf_str(text: &str) -> Result<Self> {
        let doc = roxmltree::Document::parse(text).map_err(|e| model_err(format!("not XML: {e}")))?;
        let robot = doc.root_element();
        if !robot.has_tag_name("robot") {
            return Err(model_err(format!(
                "expected a <robot> root element, got <{}>",
                robot.tag_name().name()
            )));
        }
        let mut links = robot
            .children()
            .filter(|c| c.has_tag_name("link"))
            .map(parse_link)
            .collect::<Result<Vec<_>>>()?;
        let index_of = |links: &[Link], name: &str| -> Result<usize> {
            links
                .iter()
                .position(|l| l.name == name)
                .ok_or_else(|| model_err(format!("joint refers to unknown link {name:?}")))
        };

        let mut raw = Vec::new();
        for j in robot.children().filter(|c| c.has_tag_name("joint")) {
            let name = j.attribute("name").unwrap_or_default().to_string();
            if raw.iter().any(|r: &Joint| r.name == name) {
                return Err(model_err(format!(
                    "joint {name:?}: expected unique joint names, got it twice"
                )));
            }
            let kind = j.attribute("type").unwrap_or_default();
            if kind != "revolute" {
                return Err(model_err(format!(
                    "joint {name}: expected type revolute (fold fixed joints first), got {kind:?}"
                )));
            }
            let origin = required(j, "origin")?;
            let rpy = parse_floats(origin, "rpy", [0.0; 3])?;
            if rpy.iter().any(|v| v.abs() > 1e-12) {
                return Err(model_err(format!(
                    "joint {name}: origin rotation is not supported, got rpy {rpy:?}"
                )));
            }
            let axis = Vector3::from(parse_floats(required(j, "axis")?, "xyz", [f64::NAN; 3])?);
            // A norm computed without overflow: "1e308 1e308 0" has a finite, huge norm.
            let scale = axis.amax();
            let norm = if scale > 0.0 {
                scale * (axis / scale).norm()
            } else {
                0.0
            };
            if (norm - 1.0).abs() > AXIS_TOLERANCE {
                return Err(model_err(format!(
                    "joint {name}: axis expected a unit vector (norm within {AXIS_TOLERANCE} of 1), \
                     got {} with norm {}",
                    short3(&axis),
                    short(norm)
                )));
            }
            let limit = required(j, "limit")?;
            let parent = required(j, "parent")?.attribute("link").unwrap_or_default();
            let child_name = required(j, "child")?.attribute("link").unwrap_or_default();
            raw.push(Joint {
                name,
                parent: index_of(&links, parent)?,
                child: index_of(&links, child_name)?,
                origin: Vector3::from(parse_floats(origin, "xyz", [0.0; 3])?),
                axis: axis / norm,
                lower: parse_scalar(limit, "lower")?,
                upper: parse_scalar(limit, "upper")?,
                effort: parse_scalar(limit, "effort")?,
                velocity: parse_scalar(limit, "velocity")?,
            });
        }
        let mut joints = Vec::with_capacity(12);
        for want in JOINT_NAMES {
            let at = raw
                .iter()
                .position(|j| j.name == want)
                .ok_or_else(|| model_err(format!("expected a joint named {want}, none found")))?;
            joints.push(raw.swap_remove(at));
        }
        if let Some(extra) = raw.first() {
            return Err(model_err(format!("unexpected extra joint {}", extra.name)));
        }

        if links.len() != 13 {
            return Err(model_err(format!(
                "expected 13 links (trunk, and hip, upper, lower per leg), got {}",
                links.len()
            )));
        }
        for (i, l) in links.iter().enumerate() {
            if links[..i].iter().any(|o| o.name == l.name) {
                return Err(model_err(format!(
                    "link {:?}: expected unique link names, got it twice",
                    l.name
                )));
            }
        }
        let root = tree_root(&links, &joints)?;
        if root != 0 {
            links.swap(0, root);
            for j in &mut joints {
                for idx in [&mut j.parent, &mut j.child] {
                    if *idx == 0 {
                        *idx = root;
                    } else if *idx == root {
                        *idx = 0;
                    }
                }
            }
        }
        let model = Model {
            name: robot.attribute("name").unwrap_or_default().to_string(),
            links,
            joints,
        };
        model.validate()?;
        Ok(model)
    }

    /// Checks the physical and structural rules of the module docs: ordered joint limits
    /// spanning less than a turn, positive finite efforts, velocities and sizes, masses and
    /// inertias in range, inertia tensors symmetric positive-definite and physical, bounded
    /// offsets, unit axes, one tree rooted at the trunk, and one foot sphere per calf.
    pub fn validate(&self) -> Result<()> {
        if self.links.len() != 13 || self.joints.len() != 12 {
            return Err(model_err(format!(
                "expected 13 links and 12 joints, got {} and {}",
                self.links.len(),
                self.joints.len()
            )));
        }
        for link in &self.links {
            validate_link(link)?;
        }
        for j in &self.joints {
            validate_joint(j)?;
        }
        let root = tree_root(&self.links, &self.joints)?;
        if root != 0 || self.links[0].name != "trunk" {
            return Err(model_err(format!(
                "expected the tree rooted at link \"trunk\", got root {:?}",
                self.links[root].name
            )));
        }
        // The feet: exactly one sphere on each calf link and none anywhere else.
        let calves: Vec<usize> = (0..4).map(|leg| self.joints[3 * leg + 2].child).collect();
        for (index, link) in self.links.iter().enumerate() {
            let spheres = link
                .collisions
                .iter()
                .filter(|c| matches!(c.geometry, Geometry::Sphere { .. }))
                .count();
            let expected = usize::from(calves.contains(&index));
            if spheres != expected {
                return Err(model_err(format!(
                    "link {}: expected {expected} foot sphere(s) ({}), got {spheres}",
                    link.name,
                    if expected == 1 {
                        "a calf link carries its foot"
                    } else {
                        "only the four calf links carry spheres"
                    }
                )));
            }
        }
        Ok(())
    }

    /// The A1 model shipped with the package.
    pub fn a1() -> Self {
        Self::from_urdf_str(A1_URDF).expect("the shipped model file parses")
    }

    /// Total mass, kg.
    pub fn mass(&self) -> f64 {
        self.links.iter().map(|l| l.inertial.mass).sum()
    }

    /// Torque limits of the 12 joints, N·m.
    pub fn efforts(&self) -> [f64; 12] {
        std::array::from_fn(|i| self.joints[i].effort)
    }

    /// Leg geometry for the kinematics, read from the joint origins and the foot spheres.
    pub fn leg_geometry(&self) -> LegGeometry {
        let mut g = LegGeometry::a1();
        for leg in Leg::ALL {
            let [hip, thigh, calf] = [0, 1, 2].map(|k| &self.joints[3 * leg.index() + k]);
            g.hip_positions[leg.index()] = hip.origin;
            g.abad_offset = thigh.origin.y.abs();
            g.thigh = calf.origin.norm();
            // The foot is the calf link's sphere; its centre is the foot point.
            if let Some((xyz, r)) = self.links[calf.child]
                .collisions
                .iter()
                .find_map(|c| match c.geometry {
                    Geometry::Sphere { radius } => Some((c.xyz, radius)),
                    _ => None,
                })
            {
                g.calf = xyz.norm();
                g.foot_radius = r;
            }
            for (k, joint) in [hip, thigh, calf].into_iter().enumerate() {
                g.lower[k] = joint.lower;
                g.upper[k] = joint.upper;
            }
        }
        g
    }

    /// Link masses, centres of mass and leg joint origins for the kinematics'
    /// whole-robot centre of mass ([`crate::kinematics::Kinematics::with_stability`]).
    ///
    /// Link 0 is the trunk; the joints are in leg-major order like
    /// [`JOINT_NAMES`]. The joint axes are taken to be x, y, y, as in
    /// [`Model::leg_geometry`].
    pub fn mass_model(&self) -> MassModel {
        let link = |i: usize| LinkMass {
            mass: self.links[i].inertial.mass,
            com: self.links[i].inertial.com,
        };
        MassModel {
            trunk: link(0),
            legs: std::array::from_fn(|l| std::array::from_fn(|k| link(self.joints[3 * l + k].child))),
            joint_origins: std::array::from_fn(|l| std::array::from_fn(|k| self.joints[3 * l + k].origin)),
        }
    }

    /// Offset of the foot-sphere centre in the calf link frame, per leg.
    pub fn foot_offset(&self, leg: Leg) -> Vector3<f64> {
        let calf = &self.joints[3 * leg.index() + 2];
        self.links[calf.child]
            .collisions
            .iter()
            .find_map(|c| matches!(c.geometry, Geometry::Sphere { .. }).then_some(c.xyz))
            .unwrap_or_else(|| Vector3::new(0.0, 0.0, -0.2))
    }
}

fn in_range(v: f64, (lo, hi): (f64, f64)) -> bool {
    v.is_finite() && (lo..=hi).contains(&v)
}

fn validate_link(link: &Link) -> Result<()> {
    let name = &link.name;
    let i = &link.inertial;
    if !in_range(i.mass, MASS_RANGE) {
        return Err(model_err(format!(
            "link {name}: mass expected in [{}, {}] kg, got {}",
            MASS_RANGE.0,
            MASS_RANGE.1,
            short(i.mass)
        )));
    }
    if !(i.com.iter().all(|v| v.is_finite()) && i.com.amax() <= MAX_OFFSET) {
        return Err(model_err(format!(
            "link {name}: centre of mass expected within {MAX_OFFSET} m of the link origin, got {}",
            short3(&i.com)
        )));
    }
    let t = &i.inertia;
    if !t.iter().all(|v| v.is_finite()) || (t - t.transpose()).amax() > 1e-9 * t.amax() {
        return Err(model_err(format!(
            "link {name}: inertia expected a finite symmetric tensor, got {:?}",
            t.as_slice()
        )));
    }
    let mut moments: Vec<f64> = t.symmetric_eigenvalues().iter().copied().collect();
    moments.sort_by(f64::total_cmp);
    if !moments.iter().all(|&m| in_range(m, INERTIA_RANGE)) {
        return Err(model_err(format!(
            "link {name}: inertia expected positive-definite with principal moments in \
             [{:e}, {}] kg·m², got moments ({}, {}, {})",
            INERTIA_RANGE.0,
            INERTIA_RANGE.1,
            short(moments[0]),
            short(moments[1]),
            short(moments[2])
        )));
    }
    // A rigid body's principal moments satisfy the triangle inequality I1 + I2 >= I3.
    if moments[0] + moments[1] < moments[2] * (1.0 - 1e-6) {
        return Err(model_err(format!(
            "link {name}: inertia expected physical principal moments (I1 + I2 >= I3), \
             got ({}, {}, {})",
            short(moments[0]),
            short(moments[1]),
            short(moments[2])
        )));
    }
    for c in &link.collisions {
        if c.xyz.amax() > MAX_OFFSET {
            return Err(model_err(format!(
                "link {name}: collision origin expected within {MAX_OFFSET} m, got {}",
                short3(&c.xyz)
            )));
        }
        let sizes: Vec<(&str, f64)> = match c.geometry {
            Geometry::Box { size } => vec![("box size", size.x), ("box size", size.y), ("box size", size.z)],
            Geometry::Cylinder { radius, length } => {
                vec![("cylinder radius", radius), ("cylinder length", length)]
            }
            Geometry::Sphere { radius } => vec![("sphere radius", radius)],
        };
        if let Some((what, v)) = sizes.into_iter().find(|(_, v)| !in_range(*v, SIZE_RANGE)) {
            return Err(model_err(format!(
                "link {name}: {what} expected in [{}, {}] m, got {}",
                SIZE_RANGE.0,
                SIZE_RANGE.1,
                short(v)
            )));
        }
    }
    Ok(())
}

fn validate_joint(j: &Joint) -> Result<()> {
    let name = &j.name;
    if j.lower.partial_cmp(&j.upper) != Some(std::cmp::Ordering::Less) {
        return Err(model_err(format!(
            "joint {name}: limits expected lower < upper, got lower {} and upper {}",
            short(j.lower),
            short(j.upper)
        )));
    }
    // Joint angles are read off relative rotations around the middle of the range, which
    // is unambiguous only for a range shorter than a turn.
    if j.upper - j.lower >= std::f64::consts::TAU {
        return Err(model_err(format!(
            "joint {name}: limits expected to span less than 2π rad, got [{}, {}]",
            short(j.lower),
            short(j.upper)
        )));
    }
    for (what, v, max, unit) in [
        ("effort", j.effort, MAX_EFFORT, "N·m"),
        ("velocity", j.velocity, MAX_VELOCITY, "rad/s"),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(model_err(format!(
                "joint {name}: {what} expected in (0, {max}] {unit}, got {}",
                short(v)
            )));
        }
    }
    if j.parent == j.child {
        return Err(model_err(format!(
            "joint {name}: expected a parent and a child link that differ, got the same link twice"
        )));
    }
    if j.origin.amax() > MAX_OFFSET {
        return Err(model_err(format!(
            "joint {name}: origin expected within {MAX_OFFSET} m of the parent link, got {}",
            short3(&j.origin)
        )));
    }
    Ok(())
}

/// The one link that is nobody's child, after checking that the joints form a tree over all
/// the links: no self-loop, no link with two parents, every link reachable from the root.
fn tree_root(links: &[Link], joints: &[Joint]) -> Result<usize> {
    let mut parent_of: Vec<Option<usize>> = vec![None; links.len()];
    for j in joints {
        if j.parent == j.child {
            return Err(model_err(format!(
                "joint {}: expected parent and child links that differ, got {} for both",
                j.name, links[j.child].name
            )));
        }
        if parent_of[j.child].is_some() {
            return Err(model_err(format!(
                "link {}: expected one parent joint, got a second one ({})",
                links[j.child].name, j.name
            )));
        }
        parent_of[j.child] = Some(j.parent);
    }
    let roots: Vec<usize> = (0..links.len()).filter(|&i| parent_of[i].is_none()).collect();
    let [root] = roots[..] else {
        return Err(model_err(format!(
            "expected one tree with a single root link, got {} roots",
            roots.len()
        )));
    };
    // Walk each link up to the root; more steps than links means a cycle.
    for start in 0..links.len() {
        let (mut at, mut steps) = (start, 0);
        while let Some(p) = parent_of[at] {
            at = p;
            steps += 1;
            if steps > links.len() {
                return Err(model_err(format!(
                    "link {}: expected a tree, got a cycle of joints through it",
                    links[start].name
                )));
            }
        }
    }
    Ok(root)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_model_has_13_bodies_and_12_revolute_joints() {
        let m = Model::a1();
        assert_eq!(m.links.len(), 13);
        assert_eq!(m.joints.len(), 12);
        assert_eq!(m.links[0].name, "trunk");
        for (j, name) in m.joints.iter().zip(JOINT_NAMES) {
            assert_eq!(j.name, name);
        }
    }

    #[test]
    fn folded_masses_match_the_reference_urdf() {
        // Reference: trunk 4.713 + imu 0.001; hip 0.696 + shoulder 0.001; thigh 1.013;
        // calf 0.166 + toe 0.06, four legs.
        let m = Model::a1();
        let expected = 4.714 + 4.0 * (0.697 + 1.013 + 0.226);
        assert!((m.mass() - expected).abs() < 1e-9, "{}", m.mass());
    }

    #[test]
    fn leg_geometry_read_from_the_model_matches_the_workload_figures() {
        let g = Model::a1().leg_geometry();
        assert!((g.abad_offset - 0.08505).abs() < 1e-12);
        assert!((g.thigh - 0.2).abs() < 1e-12);
        assert!((g.calf - 0.2).abs() < 1e-12);
        assert!((g.foot_radius - 0.02).abs() < 1e-12);
        assert!((g.hip_positions[1] - Vector3::new(0.183, 0.047, 0.0)).norm() < 1e-12);
        assert!((g.lower[2] + 2.69653369433).abs() < 1e-9);
        assert_eq!(Model::a1().efforts()[..3], [20.0, 55.0, 55.0]);
    }

    #[test]
    fn bad_model_files_give_errors_not_panics() {
        assert!(Model::from_urdf_str("not xml").is_err());
        assert!(Model::from_urdf_str("<robot name='x'/>").is_err());
        let broken = A1_URDF.replace("FR_lower_joint", "FR_knee");
        let err = Model::from_urdf_str(&broken).unwrap_err();
        assert!(err.to_string().contains("FR_lower_joint"), "{err}");
        let mesh = A1_URDF.replacen("<sphere radius=\"0.02\" />", "<mesh filename=\"toe.obj\" />", 1);
        assert!(Model::from_urdf_str(&mesh)
            .unwrap_err()
            .to_string()
            .contains("mesh"));
    }

    /// The error of the shipped model with the first `from` replaced by `to`.
    fn mutated(from: &str, to: &str) -> String {
        assert!(A1_URDF.contains(from), "{from}");
        Model::from_urdf_str(&A1_URDF.replacen(from, to, 1))
            .expect_err("the mutated model is rejected")
            .to_string()
    }

    fn assert_mentions(err: &str, parts: &[&str]) {
        for p in parts {
            assert!(err.contains(p), "{p:?} not in {err:?}");
        }
    }

    const FR_HIP_LIMIT: &str =
        r#"<limit effort="20" lower="-0.802851455917" upper="0.802851455917" velocity="52.4" />"#;

    #[test]
    fn shipped_model_passes_validation() {
        Model::a1().validate().unwrap();
    }

    #[test]
    fn lower_limit_above_upper_is_rejected_naming_the_joint() {
        let err = mutated(
            FR_HIP_LIMIT,
            r#"<limit effort="20" lower="0.9" upper="0.8" velocity="52.4" />"#,
        );
        assert_mentions(&err, &["FR_hip_joint", "lower < upper", "0.9", "0.8"]);
    }

    #[test]
    fn limit_range_of_a_full_turn_is_rejected() {
        let err = mutated(
            FR_HIP_LIMIT,
            r#"<limit effort="20" lower="-4" upper="4" velocity="52.4" />"#,
        );
        assert_mentions(&err, &["FR_hip_joint", "2π"]);
    }

    #[test]
    fn negative_or_zero_effort_is_rejected() {
        let err = mutated(
            FR_HIP_LIMIT,
            r#"<limit effort="-20" lower="-0.8" upper="0.8" velocity="52.4" />"#,
        );
        assert_mentions(&err, &["FR_hip_joint", "effort", "-20"]);
        let err = mutated(
            FR_HIP_LIMIT,
            r#"<limit effort="0" lower="-0.8" upper="0.8" velocity="52.4" />"#,
        );
        assert_mentions(&err, &["effort", "got 0"]);
    }

    #[test]
    fn non_positive_or_infinite_velocity_limit_is_rejected() {
        let err = mutated(
            FR_HIP_LIMIT,
            r#"<limit effort="20" lower="-0.8" upper="0.8" velocity="0" />"#,
        );
        assert_mentions(&err, &["FR_hip_joint", "velocity"]);
        let err = mutated(
            FR_HIP_LIMIT,
            r#"<limit effort="20" lower="-0.8" upper="0.8" velocity="inf" />"#,
        );
        assert_mentions(&err, &["finite", "inf"]);
    }

    #[test]
    fn non_finite_numbers_anywhere_are_rejected() {
        let err = mutated(r#"<origin xyz="0.183 -0.047 0""#, r#"<origin xyz="NaN -0.047 0""#);
        assert_mentions(&err, &["finite", "NaN"]);
        let err = mutated(r#"<mass value="4.714" />"#, r#"<mass value="1e400" />"#);
        assert_mentions(&err, &["finite", "inf"]);
    }

    #[test]
    fn missing_limit_value_is_rejected() {
        let err = mutated(
            FR_HIP_LIMIT,
            r#"<limit effort="20" upper="0.8" velocity="52.4" />"#,
        );
        assert_mentions(&err, &["lower", "got none"]);
    }

    #[test]
    fn negative_cylinder_length_is_rejected_naming_the_link() {
        let err = mutated(
            r#"<cylinder length="0.04" radius="0.046" />"#,
            r#"<cylinder length="-0.04" radius="0.046" />"#,
        );
        assert_mentions(&err, &["link FR_hip", "cylinder length", "-0.04"]);
    }

    #[test]
    fn zero_radius_and_box_side_are_rejected() {
        let err = mutated(r#"<sphere radius="0.02" />"#, r#"<sphere radius="0" />"#);
        assert_mentions(&err, &["link FR_lower", "sphere radius", "got 0"]);
        let err = mutated(
            r#"<box size="0.267 0.194 0.114" />"#,
            r#"<box size="0.267 -0.194 0.114" />"#,
        );
        assert_mentions(&err, &["link trunk", "box size", "-0.194"]);
        let err = mutated(
            r#"<cylinder length="0.04" radius="0.046" />"#,
            r#"<cylinder length="0.04" radius="1e9" />"#,
        );
        assert_mentions(&err, &["cylinder radius", "got 1000000000"]);
    }

    #[test]
    fn mass_outside_the_sane_range_is_rejected() {
        for bad in ["1e-30", "-1", "0", "1e6"] {
            let err = mutated(r#"<mass value="4.714" />"#, &format!(r#"<mass value="{bad}" />"#));
            assert_mentions(&err, &["link trunk", "mass expected in"]);
        }
    }

    #[test]
    fn non_positive_definite_inertia_is_rejected() {
        let trunk = r#"ixx="0.0169399350428""#;
        for bad in [r#"ixx="0""#, r#"ixx="-0.0169399350428""#] {
            let err = mutated(trunk, bad);
            assert_mentions(&err, &["link trunk", "positive-definite"]);
        }
        // Off-diagonal terms larger than the diagonal: an indefinite tensor.
        let err = mutated(r#"ixy="8.38741759377e-05""#, r#"ixy="0.5""#);
        assert_mentions(&err, &["link trunk", "positive-definite"]);
    }

    #[test]
    fn inertia_breaking_the_triangle_inequality_is_rejected() {
        // izz 0.0648 > ixx + iyy once iyy shrinks to 0.01: no rigid body has these moments.
        let err = mutated(r#"iyy="0.0566791903091""#, r#"iyy="0.01""#);
        assert_mentions(&err, &["link trunk", "I1 + I2 >= I3"]);
    }

    #[test]
    fn huge_or_zero_axis_is_rejected_and_near_unit_axis_normalised() {
        let axis = r#"<axis xyz="1 0 0" />"#;
        let err = mutated(axis, r#"<axis xyz="1e308 1e308 0" />"#);
        assert_mentions(&err, &["FR_hip_joint", "unit vector", "1e308"]);
        let err = mutated(axis, r#"<axis xyz="0 0 0" />"#);
        assert_mentions(&err, &["FR_hip_joint", "unit vector", "norm 0"]);
        let err = mutated(axis, r#"<axis xyz="2 0 0" />"#);
        assert_mentions(&err, &["unit vector", "norm 2"]);
        let m = Model::from_urdf_str(&A1_URDF.replacen(axis, r#"<axis xyz="1.0002 0 0" />"#, 1)).unwrap();
        assert!((m.joints[0].axis.norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn far_joint_origin_is_rejected() {
        let err = mutated(r#"<origin xyz="0.183 -0.047 0""#, r#"<origin xyz="1e6 -0.047 0""#);
        assert_mentions(&err, &["FR_hip_joint", "origin expected within"]);
    }

    #[test]
    fn self_loop_joint_is_rejected() {
        let err = mutated(r#"<child link="FR_hip" />"#, r#"<child link="trunk" />"#);
        assert_mentions(&err, &["FR_hip_joint", "differ"]);
    }

    #[test]
    fn link_with_two_parents_is_rejected() {
        let err = mutated(r#"<child link="FL_hip" />"#, r#"<child link="FR_hip" />"#);
        assert_mentions(&err, &["link FR_hip", "one parent joint"]);
    }

    #[test]
    fn joint_cycle_is_rejected() {
        // FR_hip_joint now hangs FR_hip from FR_upper, whose parent is FR_hip: a cycle
        // disconnected from the trunk.
        let err = mutated(r#"<parent link="trunk" />"#, r#"<parent link="FR_upper" />"#);
        assert_mentions(&err, &["cycle"]);
    }

    #[test]
    fn missing_link_or_extra_link_is_rejected() {
        let extra = A1_URDF.replacen("</robot>", r#"<link name="extra"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#, 1);
        let err = Model::from_urdf_str(&extra).unwrap_err().to_string();
        assert_mentions(&err, &["expected 13 links", "got 14"]);
        let dup = A1_URDF.replacen(r#"<link name="FL_hip">"#, r#"<link name="FR_hip">"#, 1);
        let err = Model::from_urdf_str(&dup).unwrap_err().to_string();
        assert!(err.contains("FR_hip") || err.contains("FL_hip"), "{err}");
    }

    #[test]
    fn wrong_number_of_foot_spheres_is_rejected() {
        let err = mutated(r#"<sphere radius="0.02" />"#, r#"<box size="0.02 0.02 0.02" />"#);
        assert_mentions(&err, &["link FR_lower", "foot sphere", "got 0"]);
        let err = mutated(
            r#"<box size="0.267 0.194 0.114" />"#,
            r#"<sphere radius="0.1" />"#,
        );
        assert_mentions(&err, &["link trunk", "foot sphere", "got 1"]);
    }

    #[test]
    fn error_numbers_are_printed_short() {
        let err = mutated(
            r#"<mass value="4.714" />"#,
            r#"<mass value="1.234567890123456e300" />"#,
        );
        assert!(err.len() < 200 && err.contains("1.23457e300"), "{err}");
    }
}
