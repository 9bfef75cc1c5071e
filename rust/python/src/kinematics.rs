//! `Kinematics`: leg FK/IK and posture IK over flat batches (Python reshapes).

use crate::{guarded, to_py};
use a1posture_core::kinematics::{Kinematics as Core, Leg, Posture, PostureAxis};
use a1posture_core::model::Model;
use nalgebra::Vector3;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn multiple_of(name: &str, v: &[f64], k: usize) -> PyResult<usize> {
    if !v.len().is_multiple_of(k) {
        return Err(PyValueError::new_err(format!(
            "{name}: expected a multiple of {k} values, got {}",
            v.len()
        )));
    }
    Ok(v.len() / k)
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
            let p = postures.as_slice()?;
            multiple_of("postures", p, 4)?;
            let out = p
                .chunks_exact(4)
                .map(|row| f(&self.kin, &Posture::from_array(row.try_into().expect("4"))).unwrap_or(f64::NAN))
                .collect();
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
                (m, None) => kin.with_model_stability(&model, m.unwrap_or(f64::NEG_INFINITY)),
                (m, Some(c)) => kin
                    .with_model_stability(&model, m.unwrap_or(f64::NEG_INFINITY))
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
            let q = q.as_slice()?;
            multiple_of("q", q, 12)?;
            let mut out = vec![0.0; q.len()];
            for (qi, oi) in q.chunks_exact(12).zip(out.chunks_exact_mut(12)) {
                for leg in Leg::ALL {
                    let k = 3 * leg.index();
                    let p = self.kin.leg_fk(leg, [qi[k], qi[k + 1], qi[k + 2]]);
                    oi[k..k + 3].copy_from_slice(p.as_slice());
                }
            }
            Ok(PyArray1::from_vec(py, out))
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
            let p = p.as_slice()?;
            let n = multiple_of("p", p, 12)?;
            let mut q = vec![0.0; p.len()];
            let mut ok = vec![false; 4 * n];
            for (i, (pi, qi)) in p.chunks_exact(12).zip(q.chunks_exact_mut(12)).enumerate() {
                for leg in Leg::ALL {
                    let k = 3 * leg.index();
                    let (angles, reachable) = self.kin.leg_ik(leg, Vector3::new(pi[k], pi[k + 1], pi[k + 2]));
                    qi[k..k + 3].copy_from_slice(&angles);
                    ok[4 * i + leg.index()] = reachable;
                }
            }
            Ok((PyArray1::from_vec(py, q), PyArray1::from_vec(py, ok)))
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
            let p = postures.as_slice()?;
            let n = multiple_of("postures", p, 4)?;
            let mut q = Vec::with_capacity(12 * n);
            let mut ok = Vec::with_capacity(n);
            for row in p.chunks_exact(4) {
                let (angles, feasible) = self
                    .kin
                    .posture_ik(&Posture::from_array(row.try_into().expect("4")));
                q.extend_from_slice(&angles);
                ok.push(feasible);
            }
            Ok((PyArray1::from_vec(py, q), PyArray1::from_vec(py, ok)))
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
            let p = postures.as_slice()?;
            let n = multiple_of("postures", p, 4)?;
            let mut out = Vec::with_capacity(4 * n);
            let mut clamped = Vec::with_capacity(n);
            for row in p.chunks_exact(4) {
                let (q, c) = self.kin.project(&Posture::from_array(row.try_into().expect("4")));
                out.extend_from_slice(&q.to_array());
                clamped.push(c);
            }
            Ok((PyArray1::from_vec(py, out), PyArray1::from_vec(py, clamped)))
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
            let p = postures.as_slice()?;
            let n = multiple_of("postures", p, 4)?;
            let mut lo = Vec::with_capacity(n);
            let mut hi = Vec::with_capacity(n);
            for row in p.chunks_exact(4) {
                let r = self
                    .kin
                    .feasible_range(axis, &Posture::from_array(row.try_into().expect("4")));
                let (a, b) = r.unwrap_or((f64::NAN, f64::NAN));
                lo.push(a);
                hi.push(b);
            }
            Ok((PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi)))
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
