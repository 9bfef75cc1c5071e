//! Frames of a robot from the core's software renderer, as (H, W, 3) uint8 arrays.

use a1posture_core::render::RenderConfig;
use a1posture_core::render::{Camera, Primitive, Renderer};
use a1posture_core::sim::Robot;
use nalgebra::Point3;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A renderer with its reusable primitive list.
#[derive(Default)]
pub struct FrameMaker {
    renderer: Renderer,
    primitives: Vec<Primitive>,
}

impl FrameMaker {
    /// Renders `robot` with the camera aimed at its trunk (size and view from `settings`, whose
    /// ranges bound the allocation); releases the GIL while drawing.
    pub fn frame<'py>(
        &mut self,
        py: Python<'py>,
        robot: &Robot,
        settings: &RenderConfig,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (width, height) = (settings.render_width, settings.render_height);
        let camera = Camera {
            view: settings.camera_view,
            distance: settings.camera_distance as f32,
            width,
            height,
            ..Camera::default()
        };
        // The settings' ranges already bound the size; checked again before allocating.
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
