//! The joint motors' model, shared by every joint model: the PD law, its discretisation over a
//! solver substep and the torque–speed curve.
//!
//! The PD law is `kp (q* − q) − c q̇⁺` with the spring on the angle at the substep's start and
//! the damping on the rate at its end (MuJoCo's implicitfast), and `c = max(kd, kp h)` for a
//! substep `h`. With `kd ≥ kp h` (the default setting) that is the PD law as written; below, the
//! damping is raised to `kp h`, which is the same as a backward-Euler spring `kp (q* − q − h q̇⁺)`
//! with the damping `kd − kp h` floored at zero. Either way a joint of any effective inertia `m`
//! is stable at any stiffness: the spring on the start angle alone diverges once
//! `kp h² > 4 m + 2 h kd`. rapier's own motor rows (the impulse and multibody joint models) get
//! the same law through [`crate::sim::SimConfig::motor_damping_for`].
//!
//! The torque–speed curve is a DC motor's at its supply voltage with the driver's speed limit:
//! a motor turning at `q̇` can push in the direction of motion with at most
//! `effort (1 − |q̇| / v_max)`, falling linearly to zero at the velocity limit `v_max`, while
//! braking keeps the whole `effort` (the curve of MuJoCo's `dcmotor` and of Isaac Lab's
//! `DCMotor`, here with the saturation torque at the effort limit, clipped to ± `effort`). Past
//! `v_max` the driver brakes whatever the PD law asks: the bound in the direction of motion falls
//! on to `−effort` by `(1 + OVERSPEED_BAND) v_max`. The bare motor line would brake with only
//! `(|q̇| / v_max − 1) effort` there, too little against the torque the other joints of a leg
//! put on a joint: under limit-to-limit targets the thighs then reach 1.2 `v_max`. Both limits
//! come from the model file's `<limit effort velocity>`. rapier's motor rows (the impulse and
//! multibody joint models) take the same curve from the vendored solver, which rebuilds each
//! row's impulse bounds every substep from the joint's rate (`rapier3d::dynamics::
//! motor_torque_bounds`, checked against [`torque_bounds`] by a test here).

/// Past the velocity limit, the share of it over which the bound in the direction of motion
/// falls from zero to full braking (the driver's speed limit).
pub const OVERSPEED_BAND: f64 = 0.02;

/// The bound in the direction of motion of a motor of torque limit `effort` turning at
/// `speed ≥ 0` with the velocity limit `vmax`, and how fast it falls with the speed
/// (`−∂bound/∂speed ≥ 0`).
fn forward_bound(effort: f64, vmax: f64, speed: f64) -> (f64, f64) {
    let x = speed / vmax;
    if x <= 1.0 {
        (effort * (1.0 - x), effort / vmax)
    } else if x < 1.0 + OVERSPEED_BAND {
        (
            -effort * (x - 1.0) / OVERSPEED_BAND,
            effort / (OVERSPEED_BAND * vmax),
        )
    } else {
        (-effort, 0.0)
    }
}

/// The torque range `(lo, hi)` a motor of torque limit `effort` can give at joint rate `v`,
/// with the velocity limit `max_velocity` (`None`: the whole `effort` at any speed).
pub fn torque_bounds(effort: f64, max_velocity: Option<f64>, v: f64) -> (f64, f64) {
    let ((lo, hi), _) = bounds_and_slopes(effort, max_velocity, v);
    (lo, hi)
}

/// [`torque_bounds`] and each bound's `−∂bound/∂v` sign-adjusted to `≥ 0`, the slope the
/// implicit step folds into the joint's diagonal.
fn bounds_and_slopes(effort: f64, max_velocity: Option<f64>, v: f64) -> ((f64, f64), (f64, f64)) {
    match max_velocity {
        Some(vmax) if v > 0.0 => {
            let (hi, slope) = forward_bound(effort, vmax, v);
            ((-effort, hi), (0.0, slope))
        }
        Some(vmax) if v < 0.0 => {
            let (lo, slope) = forward_bound(effort, vmax, -v);
            ((-lo, effort), (slope, 0.0))
        }
        // At rest, or no curve: the whole effort either way.
        Some(vmax) => ((-effort, effort), (effort / vmax, effort / vmax)),
        None => ((-effort, effort), (0.0, 0.0)),
    }
}

/// One motor over a substep `h`: `(force, diagonal)`, the generalized force at the substep's
/// start rate `v` and `h ∂(−τ)/∂q̇⁺`, the term the joint's diagonal of the (augmented) mass
/// matrix gets for the torque's dependence on the end rate. A PD torque beyond the torque-speed
/// bounds is the bound, implicit in the rate where the bound is sloped.
#[allow(clippy::too_many_arguments)]
pub fn implicit_pd(
    kp: f64,
    kd: f64,
    target: f64,
    q: f64,
    v: f64,
    h: f64,
    effort: f64,
    max_velocity: Option<f64>,
) -> (f64, f64) {
    let damping = kd.max(kp * h);
    let tau = kp * (target - q) - damping * v;
    let ((lo, hi), (lo_slope, hi_slope)) = bounds_and_slopes(effort, max_velocity, v);
    if tau > hi {
        (hi, h * hi_slope)
    } else if tau < lo {
        (lo, h * lo_slope)
    } else {
        (tau, h * damping)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_falls_linearly_to_zero_at_the_velocity_limit_and_braking_keeps_the_effort() {
        let vmax = Some(20.0);
        assert_eq!(torque_bounds(50.0, vmax, 0.0), (-50.0, 50.0));
        assert_eq!(torque_bounds(50.0, vmax, 10.0), (-50.0, 25.0));
        assert_eq!(torque_bounds(50.0, vmax, -10.0), (-25.0, 50.0));
        // Past the limit the driver brakes, fully by (1 + OVERSPEED_BAND) v_max.
        let (lo, hi) = torque_bounds(50.0, vmax, 20.0 * (1.0 + 0.5 * OVERSPEED_BAND));
        assert!(lo == -50.0 && (hi + 25.0).abs() < 1e-9);
        assert_eq!(torque_bounds(50.0, vmax, 30.0), (-50.0, -50.0));
        assert_eq!(torque_bounds(50.0, vmax, -30.0), (50.0, 50.0));
        assert_eq!(torque_bounds(50.0, None, 1e6), (-50.0, 50.0));
    }

    #[test]
    fn pd_is_the_written_law_while_kd_covers_kp_h_and_saturates_on_the_curve() {
        // Unsaturated, kd >= kp h: kp (q* - q) - kd v, damping implicit.
        let (f, d) = implicit_pd(60.0, 2.0, 0.1, 0.0, 1.0, 0.005, 55.0, Some(28.6));
        assert!((f - (6.0 - 2.0)).abs() < 1e-12 && (d - 0.01).abs() < 1e-12);
        // kd = 0: the damping is kp h.
        let (f, d) = implicit_pd(1000.0, 0.0, 0.01, 0.0, 1.0, 0.005, 55.0, None);
        assert!((f - (10.0 - 5.0)).abs() < 1e-12 && (d - 0.025).abs() < 1e-12);
        // Saturated on the sloped part of the curve: the bound, its slope implicit.
        let (f, d) = implicit_pd(1000.0, 2.0, 1.0, 0.0, 14.3, 0.005, 55.0, Some(28.6));
        assert!((f - 27.5).abs() < 1e-9 && (d - 0.005 * 55.0 / 28.6).abs() < 1e-12);
        // Past the velocity limit the motor brakes whatever the PD law asks: within the band
        // on a slope, implicit; beyond it with the whole effort.
        let v = 28.6 * (1.0 + 0.5 * OVERSPEED_BAND);
        let (f, d) = implicit_pd(1000.0, 2.0, 1.0, 0.0, v, 0.005, 55.0, Some(28.6));
        assert!((f + 27.5).abs() < 1e-9 && (d - 0.005 * 55.0 / (OVERSPEED_BAND * 28.6)).abs() < 1e-12);
        let (f, d) = implicit_pd(1000.0, 2.0, 1.0, 0.0, 40.0, 0.005, 55.0, Some(28.6));
        assert!(f == -55.0 && d == 0.0);
    }

    #[test]
    fn rapiers_multibody_motors_brake_past_the_limit_over_the_same_band() {
        assert_eq!(rapier3d::dynamics::MOTOR_OVERSPEED_BAND, OVERSPEED_BAND as f32);
    }

    /// rapier's motor rows and multibody motors bound the torque by the same curve.
    #[test]
    fn rapiers_motors_follow_the_same_torque_speed_curve() {
        for effort in [20.0, 55.0] {
            for vmax in [None, Some(28.6), Some(52.4)] {
                for k in -200..=200 {
                    let v = k as f64 * 0.35;
                    let (lo, hi) = torque_bounds(effort, vmax, v);
                    let (rlo, rhi, _, _) = rapier3d::dynamics::motor_torque_bounds(
                        effort as f32,
                        vmax.unwrap_or(0.0) as f32,
                        v as f32,
                    );
                    let tol = 1e-4 * effort;
                    assert!(
                        (lo - rlo as f64).abs() < tol && (hi - rhi as f64).abs() < tol,
                        "effort {effort} vmax {vmax:?} v {v}: ({lo}, {hi}) against rapier's ({rlo}, {rhi})"
                    );
                }
            }
        }
    }

    /// A single joint of small inertia under a stiff spring and no damping stays bounded with
    /// this law and diverges with the spring on the start angle and no damping floor.
    #[test]
    fn a_stiff_undamped_joint_is_stable() {
        let (m, kp, h) = (1e-3, 1000.0, 0.005);
        let run = |floor: bool| {
            let (mut q, mut v) = (0.5f64, 0.0f64);
            // 200 steps: the explicit spring grows about 23-fold a step, past f64 by 2000.
            for _ in 0..200 {
                let (f, d) = if floor {
                    implicit_pd(kp, 0.0, 0.0, q, v, h, 1e9, None)
                } else {
                    (-kp * q, 0.0)
                };
                v += h * f / (m + d);
                q += h * v;
            }
            q.abs().max(v.abs())
        };
        assert!(run(true) < 1.0);
        assert!(run(false) > 1e6);
    }
}
