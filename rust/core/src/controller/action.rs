//! From the policy's action to joint targets: clipping, the action filter, the posture
//! head's integrator, and the absolute action map.

use super::config::{ActionHead, ControllerConfig, MAX_ACT_DIM};
use super::standing_pose;

/// The applied action of `action` (length `config.action_dim()`), zero-padded: clipped to
/// [-1, 1]; the posture head's four corrections integrated when `posture_integral > 0`
/// (`prev + posture_integral · a`, held within ±1); every other entry through the action
/// filter (`α · prev + (1 - α) · a`).
pub fn applied_action(
    config: &ControllerConfig,
    prev: &[f64; MAX_ACT_DIM],
    action: &[f64],
) -> [f64; MAX_ACT_DIM] {
    let alpha = config.action_filter;
    let integral = match config.action_head {
        ActionHead::Posture if config.posture_integral > 0.0 => 4,
        _ => 0,
    };
    let rate = config.posture_integral;
    let mut a = [0.0; MAX_ACT_DIM];
    for (k, v) in action.iter().enumerate() {
        let v = v.clamp(-1.0, 1.0);
        a[k] = if k < integral {
            (prev[k] + rate * v).clamp(-1.0, 1.0)
        } else if alpha > 0.0 {
            alpha * prev[k] + (1.0 - alpha) * v
        } else {
            v
        };
    }
    a
}

/// Joint targets of an absolute joint action: per joint and per side, [-1, 1] × `scale`
/// onto the range from the standing pose to the joint limit (zero action = standing).
pub fn absolute_targets(action: &[f64], lower: &[f64; 12], upper: &[f64; 12], scale: f64) -> [f64; 12] {
    let stand = standing_pose();
    std::array::from_fn(|i| {
        let side = if action[i] >= 0.0 {
            upper[i] - stand[i]
        } else {
            stand[i] - lower[i]
        };
        stand[i] + scale * action[i] * side
    })
}

/// The absolute joint action whose targets are `q` (the inverse of [`absolute_targets`]),
/// clipped to [-1, 1].
pub fn absolute_action(q: &[f64; 12], lower: &[f64; 12], upper: &[f64; 12], scale: f64) -> [f64; 12] {
    let stand = standing_pose();
    std::array::from_fn(|i| {
        let d = q[i] - stand[i];
        let side = if d >= 0.0 {
            upper[i] - stand[i]
        } else {
            stand[i] - lower[i]
        };
        if scale * side > 0.0 {
            (d / (scale * side)).clamp(-1.0, 1.0)
        } else {
            0.0
        }
    })
}
