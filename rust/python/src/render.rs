//! Frames of a robot from the core's software renderer, as (H, W, 3) uint8 arrays.

use a1posture_core::render::{Camera, Primitive, Renderer, View};
use a1posture_core::sim::Robot;
use nalgebra::Point3;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Parses a view name: follow, side, front, rear, top, bottom.
pub fn parse_view(name: &str) -> PyResult<View> {
    Ok(match name {
        "follow" => View::Follow,
        "side" => View::Side,
        "front" => View::Front,
        "rear" => View::Rear,
        "top" => View::Top,
        "bottom" => View::Bottom,
        other => {
            return Err(PyValueError::new_err(format!(
                "view: expected one of 'follow', 'side', 'front', 'rear', 'top', 'bottom', got {other:?}"
            )))
        }
    })
}

/// A renderer with its reusable primitive list.
#[derive(Default)]
pub struct FrameMaker {
    renderer: Renderer,
    primitives: Vec<Primitive>,
}

impl FrameMaker {
    /// Renders `robot` with the camera aimed at its trunk; releases the GIL while drawing.
    pub fn frame<'py>(
        &mut self,
        py: Python<'py>,
        robot: &Robot,
        width: usize,
        height: usize,
        view: &str,
        distance: f32,
    ) -> PyResult<Bound<'py, PyAny>> {
        let camera = Camera {
            view: parse_view(view)?,
            distance,
            width,
            height,
            ..Camera::default()
        };
        robot.render_primitives(&mut self.primitives);
        let t = robot.state().base_pos;
        let target = Point3::new(t[0] as f32, t[1] as f32, t[2] as f32);
        let mut out = vec![0u8; width.saturating_mul(height).saturating_mul(3)];
        let (renderer, primitives) = (&mut self.renderer, &self.primitives);
        py.detach(|| renderer.render(&camera, target, primitives, &mut out))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyArray1::from_vec(py, out)
            .reshape([height, width, 3])?
            .into_any())
    }
}
