//! The A1 model: links, joints and collision primitives read from the project's URDF.
//!
//! The model file (`rust/core/assets/a1.urdf`) is the reference A1 description with
//! its fixed-joint links folded into their parents by `tools/fold_urdf.py`: 13 links and 12
//! revolute joints. The loader accepts that shape of URDF and nothing more exotic: revolute
//! joints without origin rotation, boxes, cylinders and spheres.

use crate::error::{Error, Result};
use crate::kinematics::{Leg, LegGeometry};
use nalgebra::{Matrix3, Rotation3, Vector3};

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
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Geometry {
    /// Box with full side lengths.
    Box { size: Vector3<f64> },
    /// Cylinder along its local z axis.
    Cylinder { radius: f64, length: f64 },
    /// Sphere.
    Sphere { radius: f64 },
}

/// One collision primitive: geometry and its pose in the link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// Offset of the primitive's centre from the link origin.
    pub xyz: Vector3<f64>,
    /// Orientation of the primitive in the link frame.
    pub rotation: Rotation3<f64>,
    /// Shape and size.
    pub geometry: Geometry,
}

/// Mass properties of a link, in the link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, link axes.
    pub inertia: Matrix3<f64>,
}

/// A rigid link.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// URDF link name.
    pub name: String,
    /// Mass properties.
    pub inertial: Inertial,
    /// Collision primitives.
    pub collisions: Vec<Collision>,
}

/// A revolute joint between two links.
#[derive(Debug, Clone, PartialEq)]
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
#[derive(Debug, Clone, PartialEq)]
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

fn parse_floats<const N: usize>(node: roxmltree::Node, attr: &str, default: [f64; N]) -> Result<[f64; N]> {
    let Some(text) = node.attribute(attr) else {
        return Ok(default);
    };
    let values: Vec<f64> = text
        .split_whitespace()
        .map(|v| v.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| model_err(format!("<{}> {attr}=\"{text}\": {e}", node.tag_name().name())))?;
    values.try_into().map_err(|v: Vec<f64>| {
        model_err(format!(
            "<{}> {attr}: expected {N} numbers, got {}",
            node.tag_name().name(),
            v.len()
        ))
    })
}

fn parse_scalar(node: roxmltree::Node, attr: &str) -> Result<f64> {
    let [v] = parse_floats::<1>(node, attr, [f64::NAN])?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(model_err(format!(
            "<{}> needs a finite {attr}",
            node.tag_name().name()
        )))
    }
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
    let name = node.attribute("name").unwrap_or_default().to_string();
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
        .expect("six names give six values");
    let tensor = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
    let inertia = rot.matrix() * tensor * rot.matrix().transpose();
    if mass <= 0.0 {
        return Err(model_err(format!(
            "link {name}: mass must be positive, got {mass}"
        )));
    }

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
            if axis.norm().is_nan() || axis.norm() == 0.0 {
                return Err(model_err(format!("joint {name}: axis must be a non-zero vector")));
            }
            let limit = required(j, "limit")?;
            let parent = required(j, "parent")?.attribute("link").unwrap_or_default();
            let child_name = required(j, "child")?.attribute("link").unwrap_or_default();
            raw.push(Joint {
                name,
                parent: index_of(&links, parent)?,
                child: index_of(&links, child_name)?,
                origin: Vector3::from(parse_floats(origin, "xyz", [0.0; 3])?),
                axis: axis.normalize(),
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

        // The root is the link that is nobody's child; put it first.
        let children: Vec<usize> = joints.iter().map(|j| j.child).collect();
        let roots: Vec<usize> = (0..links.len()).filter(|i| !children.contains(i)).collect();
        if roots.len() != 1 || links.len() != 13 {
            return Err(model_err(format!(
                "expected 13 links forming one tree, got {} links and {} roots",
                links.len(),
                roots.len()
            )));
        }
        let root = roots[0];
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
        Ok(Model {
            name: robot.attribute("name").unwrap_or_default().to_string(),
            links,
            joints,
        })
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
}
