//! Frames of a robot from the core's software renderer, as (H, W, 3) uint8 arrays.

use crate::int_arg;
use a1posture_core::render::{Camera, Primitive, Renderer, View, MAX_DIMENSION};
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
    /// `width` and `height` (default 640×480) are integers in 1..=[`MAX_DIMENSION`], checked
    /// before the frame is allocated.
    pub fn frame<'py>(
        &mut self,
        py: Python<'py>,
        robot: &Robot,
        width: Option<&Bound<'py, PyAny>>,
        height: Option<&Bound<'py, PyAny>>,
        view: &str,
        distance: f32,
    ) -> PyResult<Bound<'py, PyAny>> {
        let d = Camera::default();
        let size = |name, v: Option<&Bound<'py, PyAny>>, default| match v {
            Some(v) => Ok::<_, PyErr>(int_arg(name, v, 1, MAX_DIMENSION as i128)? as usize),
            None => Ok(default),
        };
        let (width, height) = (size("width", width, d.width)?, size("height", height, d.height)?);
        let camera = Camera {
            view: parse_view(view)?,
            distance,
            width,
            height,
            ..Camera::default()
        };
        camera
            .check_size()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        robot.render_primitives(&mut self.primitives);
        let t = robot.state().base_pos;
        let target = Point3::new(t[0] as f32, t[1] as f32, t[2] as f32);
        let mut out = vec![0u8; width * height * 3];
        let (renderer, primitives) = (&mut self.renderer, &self.primitives);
        py.detach(|| renderer.render(&camera, target, primitives, &mut out))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyArray1::from_vec(py, out)
            .reshape([height, width, 3])?
            .into_any())
    }
}
