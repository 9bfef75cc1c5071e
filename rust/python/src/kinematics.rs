//! `Kinematics`: leg FK/IK and posture IK over flat batches (Python reshapes).

use crate::{guarded, to_py};
use a1posture_core::kinematics::{Kinematics as Core, Leg, Posture, PostureAxis};
use a1posture_core::model::Model;
use nalgebra::Vector3;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// `f` of each `K`-value row of the flat array `flat` (called `name` in errors), in order.
fn map_rows<const K: usize, R>(name: &str, flat: &[f64], f: impl FnMut([f64; K]) -> R) -> PyResult<Vec<R>> {
    if !flat.len().is_multiple_of(K) {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a multiple of {K} values, got {}",
            flat.len()
        )));
    }
    Ok(flat
        .chunks_exact(K)
        .map(|row| row.try_into().expect("K values"))
        .map(f)
        .collect())
}

/// Rows of (values, flags) as one flat float array and one flat flag array.
fn flat_pairs<const N: usize, F: Copy + numpy::Element, const M: usize>(
    py: Python<'_>,
    rows: Vec<([f64; N], [F; M])>,
) -> (Bound<'_, PyArray1<f64>>, Bound<'_, PyArray1<F>>) {
    let (values, flags): (Vec<_>, Vec<_>) = rows.into_iter().unzip();
    (
        PyArray1::from_vec(py, values.concat()),
        PyArray1::from_vec(py, flags.concat()),
    )
}

/// Analytic kinematics of one model; every method takes and returns flat float64 arrays.
#[pyclass(module = "a1posture._native", frozen)]
pub struct Kinematics {
    kin: Core,
}

impl Kinematics {
    /// `f` of each posture of a flat (n·4) array, NaN where it has no value.
    fn per_posture<'py>(
        &self,
        py: Python<'py>,
        postures: PyReadonlyArray1<'_, f64>,
        f: fn(&Core, &Posture) -> Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(|| {
            let out = map_rows("postures", postures.as_slice()?, |row| {
                f(&self.kin, &Posture::from_array(row)).unwrap_or(f64::NAN)
            })?;
            Ok(PyArray1::from_vec(py, out))
        })
    }
}

#[pymethods]
impl Kinematics {
    /// `stability_margin` (m): when given, feasibility, `project` and `feasible_range` also
    /// require the whole-robot centre of mass to lie that far inside the support polygon of
    /// the feet; `-inf` only enables `stability_margin()`. `ground_clearance` (m): when given,
    /// they also require the trunk box and the knees to stay that high above the ground.
    /// Both `None`: purely kinematic.
    #[new]
    #[pyo3(signature = (model_urdf, stability_margin=None, ground_clearance=None))]
    fn new(model_urdf: &str, stability_margin: Option<f64>, ground_clearance: Option<f64>) -> PyResult<Self> {
        guarded(|| {
            let model = Model::from_urdf_str(model_urdf).map_err(to_py)?;
            for (name, v) in [
                ("stability_margin", stability_margin),
                ("ground_clearance", ground_clearance),
            ] {
                if v.is_some_and(f64::is_nan) {
                    return Err(PyValueError::new_err(format!(
                        "{name}: expected a number, got nan"
                    )));
                }
            }
            let kin = Core::new(model.leg_geometry());
            let kin = match (stability_margin, ground_clearance) {
                (None, None) => kin,
                (m, None) => kin.with_stability(model.mass_model(), m.unwrap_or(f64::NEG_INFINITY)),
                (m, Some(c)) => kin
                    .with_stability(model.mass_model(), m.unwrap_or(f64::NEG_INFINITY))
                    .with_ground_clearance(c, a1posture_core::task::trunk_half_extents(&model)),
            };
            Ok(Self { kin })
        })
    }

    /// Postures (n·4) → lowest point of the trunk box and the knees above the ground (n, m),
    /// NaN where a leg cannot reach or without a mass model.
    fn ground_clearance<'py>(
        &self,
        py: Python<'py>,
        postures: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.per_posture(py, postures, Core::ground_clearance)
    }

    /// Required stability margin (m), `None` if purely kinematic.
    #[getter]
    fn required_stability_margin(&self) -> Option<f64> {
        self.kin.stability().map(|(_, m)| m)
    }

    /// Postures (n·4) → stability margin (n, m): signed distance of the centre of mass to
    /// the nearest support-polygon edge, NaN for a non-finite posture or without a mass model.
    fn stability_margin<'py>(
        &self,
        py: Python<'py>,
        postures: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.per_posture(py, postures, Core::stability_margin)
    }

    /// Joint angles (n·12) → foot centres relative to each hip joint (n·12).
    fn leg_fk<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guarded(|| {
            let rows = map_rows("q", q.as_slice()?, |q: [f64; 12]| {
                let mut out = [0.0; 12];
                for leg in Leg::ALL {
                    let k = 3 * leg.index();
                    let p = self.kin.leg_fk(leg, [q[k], q[k + 1], q[k + 2]]);
                    out[k..k + 3].copy_from_slice(p.as_slice());
                }
                out
            })?;
            Ok(PyArray1::from_vec(py, rows.concat()))
        })
    }

    /// Foot centres (n·12) → (joint angles n·12, reachable n·4).
    #[allow(clippy::type_complexity)]
    fn leg_ik<'py>(
        &self,
        py: Python<'py>,
        p: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>)> {
        guarded(|| {
            let rows = map_rows("p", p.as_slice()?, |p: [f64; 12]| {
                let (mut q, mut ok) = ([0.0; 12], [false; 4]);
                for leg in Leg::ALL {
                    let k = 3 * leg.index();
                    let (angles, reachable) = self.kin.leg_ik(leg, Vector3::new(p[k], p[k + 1], p[k + 2]));
                    q[k..k + 3].copy_from_slice(&angles);
                    ok[leg.index()] = reachable;
                }
                (q, ok)
            })?;
            Ok(flat_pairs(py, rows))
        })
    }

    /// Postures (n·4: roll, pitch, yaw, height) → (joint angles n·12, feasible n).
    #[allow(clippy::type_complexity)]
    fn posture_ik<'py>(
        &self,
        py: Python<'py>,
        postures: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>)> {
        guarded(|| {
            let rows = map_rows("postures", postures.as_slice()?, |row| {
                let (angles, feasible) = self.kin.posture_ik(&Posture::from_array(row));
                (angles, [feasible])
            })?;
            Ok(flat_pairs(py, rows))
        })
    }

    /// Postures (n·4) → (projected postures n·4, clamped n).
    #[allow(clippy::type_complexity)]
    fn project<'py>(
        &self,
        py: Python<'py>,
        postures: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>)> {
        guarded(|| {
            let rows = map_rows("postures", postures.as_slice()?, |row| {
                let (q, clamped) = self.kin.project(&Posture::from_array(row));
                (q.to_array(), [clamped])
            })?;
            Ok(flat_pairs(py, rows))
        })
    }

    /// Feasible interval of `axis` (0 roll, 1 pitch, 2 yaw, 3 height) for each posture (n·4):
    /// (low n, high n), NaN where no value is feasible.
    #[allow(clippy::type_complexity)]
    fn feasible_range<'py>(
        &self,
        py: Python<'py>,
        axis: usize,
        postures: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        guarded(|| {
            let axis = PostureAxis::from_index(axis)
                .ok_or_else(|| PyValueError::new_err(format!("axis: expected 0..=3, got {axis}")))?;
            let rows = map_rows("postures", postures.as_slice()?, |row| {
                let (lo, hi) = self
                    .kin
                    .feasible_range(axis, &Posture::from_array(row))
                    .unwrap_or((f64::NAN, f64::NAN));
                ([lo], [hi])
            })?;
            Ok(flat_pairs(py, rows))
        })
    }

    /// The box commands are drawn from: (lower (4,), upper (4,)).
    fn posture_limits(&self) -> ([f64; 4], [f64; 4]) {
        (self.kin.limits.lower.to_array(), self.kin.limits.upper.to_array())
    }

    /// The nominal posture (roll, pitch, yaw, height).
    fn nominal_posture(&self) -> [f64; 4] {
        self.kin.nominal_posture().to_array()
    }

    /// Nominal foot-centre positions on the ground, world frame, (4, 3) as nested lists.
    fn nominal_feet(&self) -> Vec<[f64; 3]> {
        self.kin.nominal_feet.iter().map(|p| [p.x, p.y, p.z]).collect()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Kinematics>()
}
