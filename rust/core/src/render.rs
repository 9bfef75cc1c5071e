//! Small CPU software renderer for Gymnasium's `render_mode="rgb_array"`.
//!
//! Draws boxes, cylinders and spheres (the visual primitives of the A1 model)
//! over a grid floor and a sky gradient into a caller-owned RGB byte buffer.
//! It needs no GPU and no display, so it works in headless CI and inside
//! vectorised environments. Everything is `f32`, single-threaded and free of
//! `unsafe`; a 640x480 frame with a few dozen primitives takes a few
//! milliseconds in a release build.
//!
//! Conventions: the world frame is z-up and in metres, the floor is the plane
//! z = 0, and the output is row-major, top row first, three bytes (R, G, B)
//! per pixel, i.e. the memory layout of an `(height, width, 3)` `uint8` NumPy
//! array.
//!
//! Pipeline per frame: blob shadows are splatted into a per-pixel darkness
//! buffer, then one pass over all pixels ray-casts the floor (analytically
//! filtered grid lines, distance fog) or the sky and seeds the depth buffer,
//! then each primitive's cached unit mesh is scaled, posed, shaded per vertex,
//! clipped against the near plane and rasterised with a depth test. When the
//! camera is below the floor (the `Bottom` view) the floor is instead blended
//! over the finished image as translucent glass so the feet stay visible.

use crate::error::{Error, Result};
use crate::spec::{float, int, Group, Kind};
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;
use std::fmt;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// Largest accepted [`Camera::width`] or [`Camera::height`], in pixels.
///
/// Bounds the depth and shadow buffers (8 bytes per pixel) the renderer
/// allocates, so a garbage size fails cleanly instead of allocating gigabytes.
pub const MAX_DIMENSION: usize = 4096;

/// Near clipping distance in metres. Small so a camera almost touching the
/// robot still draws it; depth is stored as 1/w, whose precision does not
/// collapse with a small near plane the way z/w does.
const NEAR: f32 = 0.005;

/// Factor on the floor's 1/w: 0.01 % farther, i.e. 0.1 mm at 1 m, well
/// above the raster's interpolation error and far below anything visible.
const FLOOR_DEPTH_BIAS: f32 = 1.0 - 1e-4;

/// Slack on the barycentric inside test, so pixel centres lying exactly on an
/// edge shared by two triangles are never dropped by both (no cracks). The
/// resulting overlap is far below a pixel and hidden by the depth test.
const EDGE_EPS: f32 = 1e-5;

// Lighting. The key light comes from the front-left and above; the fill is a
// headlight from the camera so faces turned away from the key light (e.g. the
// trunk's rear in the Rear view) stay readable instead of going flat black.
const KEY_LIGHT: [f32; 3] = [0.35, 0.55, 0.76];
const AMBIENT: f32 = 0.25;
const SKY_AMBIENT: f32 = 0.08;
const KEY: f32 = 0.6;
const HEADLIGHT: f32 = 0.32;

// Palette, in 0..255 floating point so blending needs no conversions.
const SKY_HORIZON: [f32; 3] = [222.0, 229.0, 237.0];
const SKY_ZENITH: [f32; 3] = [108.0, 152.0, 212.0];
const UNDERGROUND: [f32; 3] = [150.0, 154.0, 160.0];
const FLOOR_A: [f32; 3] = [200.0, 203.0, 208.0];
const FLOOR_B: [f32; 3] = [186.0, 190.0, 196.0];
const MINOR_LINE: [f32; 3] = [150.0, 155.0, 163.0];
const MAJOR_LINE: [f32; 3] = [105.0, 111.0, 122.0];

// Floor grid: thin lines every 0.1 m, bolder ones every 0.5 m, and a faint
// 0.5 m checker so motion over the floor reads even where lines are filtered
// away.
const MINOR_SPACING: f32 = 0.1;
const MINOR_HALF_WIDTH: f32 = 0.0012;
const MAJOR_SPACING: f32 = 0.5;
const MAJOR_HALF_WIDTH: f32 = 0.0025;

// Camera depth (m) over which the floor fades into the horizon colour; this
// hides the far-field aliasing and gives a clean horizon line.
const FOG_START: f32 = 2.5;
const FOG_END: f32 = 12.0;

// Blob shadows: darkness right under a primitive touching the floor, and the
// height of its lowest point at which the blob has faded out completely.
const SHADOW_STRENGTH: f32 = 0.38;
const SHADOW_MAX_HEIGHT: f32 = 0.6;

// Tessellation of the unit meshes: the fine ones keep a smooth silhouette on
// a sphere or cylinder filling a quarter of a 640x480 frame; the coarse ones
// are used below `COARSE_BELOW_PX` projected radius (feet and knees are a
// few pixels across), where the fine mesh's triangle setup would dominate.
const CYLINDER_SEGMENTS: usize = 24;
const SPHERE_STACKS: usize = 12;
const SPHERE_SLICES: usize = 20;
const COARSE_CYLINDER_SEGMENTS: usize = 10;
const COARSE_SPHERE_STACKS: usize = 6;
const COARSE_SPHERE_SLICES: usize = 10;
const COARSE_BELOW_PX: f32 = 16.0;

/// Geometry of one primitive, in its own local frame and centred on its pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Rectangular box.
    Box {
        /// Half the edge lengths along local x, y and z, in metres (>= 0).
        half_extents: Vector3<f32>,
    },
    /// Capped cylinder whose axis is the local z axis.
    Cylinder {
        /// Radius in metres (>= 0).
        radius: f32,
        /// Half the length along local z, in metres (>= 0).
        half_height: f32,
    },
    /// Sphere.
    Sphere {
        /// Radius in metres (>= 0).
        radius: f32,
    },
}

/// One coloured shape placed in the world.
///
/// Primitives with a non-finite pose or size, or a negative size, are skipped
/// silently so that a diverged simulation still renders; zero sizes are fine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    /// Geometry in the local frame.
    pub shape: Shape,
    /// Local-to-world transform (world frame z-up, metres).
    pub pose: Isometry3<f32>,
    /// Base colour as sRGB bytes; lighting scales it.
    pub color: [u8; 3],
}

/// Where the camera sits relative to the target.
///
/// Every view is fixed in the world frame (it does not turn with the robot);
/// the camera is [`Camera::distance`] metres from the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum View {
    /// Three-quarter chase view from behind (-x), to the left (+y) and
    /// above (about 22 degrees elevation).
    #[default]
    Follow,
    /// From +y (the robot's left side) looking towards -y, raised about
    /// 8 degrees so the floor grid reads; +x is on the left of the image.
    Side,
    /// From +x looking back at the robot's face, raised about 8 degrees.
    Front,
    /// From -x looking forwards, raised about 8 degrees.
    Rear,
    /// From straight above looking down; +x points up in the image.
    Top,
    /// From straight below looking up through the floor, which is drawn as
    /// translucent glass so the feet and underside are visible; +x points up
    /// in the image and +y to the right (mirrored compared with [`View::Top`]).
    Bottom,
}

crate::choice_setting!(View {
    View::Follow => "follow",
    View::Side => "side",
    View::Front => "front",
    View::Rear => "rear",
    View::Top => "top",
    View::Bottom => "bottom",
});

impl View {
    /// Every view, in the order the docs list them.
    pub const ALL: [View; 6] = [
        View::Follow,
        View::Side,
        View::Front,
        View::Rear,
        View::Top,
        View::Bottom,
    ];

    /// Unit direction from the target to the eye, and the world vector that
    /// should point up in the image.
    fn eye_direction(self) -> (Vector3<f32>, Vector3<f32>) {
        let z = Vector3::z();
        match self {
            View::Follow => (from_angles(150.0, 22.0), z),
            View::Side => (from_angles(90.0, 8.0), z),
            View::Front => (from_angles(0.0, 8.0), z),
            View::Rear => (from_angles(180.0, 8.0), z),
            // Straight up/down is parallel to z, so these need another up.
            View::Top => (z, Vector3::x()),
            View::Bottom => (-z, Vector3::x()),
        }
    }
}

/// Unit vector at `azimuth_deg` around z from +x and `elevation_deg` above
/// the xy plane.
fn from_angles(azimuth_deg: f32, elevation_deg: f32) -> Vector3<f32> {
    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
}

/// Camera placement and image size.
///
/// `distance` must be finite and > 0, `fov_y_deg` finite and strictly between
/// 0 and 180, and `width`/`height` between 1 and [`MAX_DIMENSION`]; otherwise
/// [`Renderer::render`] returns an error. The output buffer must hold exactly
/// `width * height * 3` bytes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Viewing direction preset.
    pub view: View,
    /// Eye-to-target distance in metres.
    pub distance: f32,
    /// Vertical field of view in degrees (the horizontal one follows from
    /// the aspect ratio; pixels are square).
    pub fov_y_deg: f32,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
}

impl Camera {
    /// Checks the image size alone, so a caller can refuse a size before allocating the
    /// `width * height * 3` bytes of output.
    pub fn check_size(&self) -> Result<()> {
        let (width, height) = (self.width, self.height);
        if width == 0 || height == 0 || width > MAX_DIMENSION || height > MAX_DIMENSION {
            return Err(invalid_dimensions(width, height));
        }
        Ok(())
    }
}

impl Default for Camera {
    /// Follow view, 1.2 m away, 45 degree vertical field of view, 640x480.
    fn default() -> Self {
        Camera {
            view: View::Follow,
            distance: 1.2,
            fov_y_deg: 45.0,
            width: 640,
            height: 480,
        }
    }
}

// The frame size and camera of the env's `render()`, declared as the env's other settings are.
crate::settings! {
    /// Frame size and camera of `render()`.
    pub struct RenderConfig [Group::Render] {
        nested {}
        /// Width of rendered frames.
        render_width: usize = 640, int(16, 4096), "px";
        /// Height of rendered frames.
        render_height: usize = 480, int(16, 4096), "px";
        /// Camera of rendered frames.
        camera_view: View = View::Follow, Kind::Choice(View::NAMES), "";
        /// Distance of the camera from the trunk.
        camera_distance: f64 = 1.2, float(0.2, 20.0), "m";
    }
}

/// An image size outside 1..=[`MAX_DIMENSION`] pixels.
fn invalid_dimensions(width: usize, height: usize) -> Error {
    Error::OutOfRange {
        name: "image size".into(),
        expected: format!("width and height each between 1 and {MAX_DIMENSION} pixels"),
        got: format!("{width}x{height}"),
    }
}

/// Unit mesh: positions double as the sample points of the unit shape, with
/// per-vertex normals (split at box edges and cylinder rims so those stay
/// sharp) and counter-clockwise triangles seen from outside.
#[derive(Debug, Clone, Default)]
struct Mesh {
    positions: Vec<Vector3<f32>>,
    normals: Vec<Vector3<f32>>,
    triangles: Vec<[u16; 3]>,
}

impl Mesh {
    fn push_vertex(&mut self, position: Vector3<f32>, normal: Vector3<f32>) -> u16 {
        self.positions.push(position);
        self.normals.push(normal);
        // Meshes are built from small constants, far below u16::MAX vertices.
        (self.positions.len() - 1) as u16
    }

    /// Cube [-1, 1]^3: scaling by the half extents gives the box.
    fn unit_box() -> Mesh {
        let mut mesh = Mesh::default();
        let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
        // (normal, u, v) with u x v = normal, so the corners below wind
        // counter-clockwise seen from outside.
        let faces = [
            (x, y, z),
            (-x, -y, z),
            (y, z, x),
            (-y, -z, x),
            (z, x, y),
            (-z, -x, y),
        ];
        for (n, u, v) in faces {
            let a = mesh.push_vertex(n - u - v, n);
            let b = mesh.push_vertex(n + u - v, n);
            let c = mesh.push_vertex(n + u + v, n);
            let d = mesh.push_vertex(n - u + v, n);
            mesh.triangles.push([a, b, c]);
            mesh.triangles.push([a, c, d]);
        }
        mesh
    }

    /// Radius 1, z from -1 to 1: scaling by (r, r, half_height) gives the
    /// cylinder.
    fn unit_cylinder(segments: usize) -> Mesh {
        let mut mesh = Mesh::default();
        let n = segments;
        let ring: Vec<(f32, f32)> = (0..n)
            .map(|i| {
                let a = 2.0 * PI * i as f32 / n as f32;
                (a.cos(), a.sin())
            })
            .collect();
        // Side: smooth radial normals.
        let side: Vec<(u16, u16)> = ring
            .iter()
            .map(|&(c, s)| {
                let normal = Vector3::new(c, s, 0.0);
                let bottom = mesh.push_vertex(Vector3::new(c, s, -1.0), normal);
                let top = mesh.push_vertex(Vector3::new(c, s, 1.0), normal);
                (bottom, top)
            })
            .collect();
        for i in 0..n {
            let (b0, t0) = side[i];
            let (b1, t1) = side[(i + 1) % n];
            mesh.triangles.push([b0, b1, t1]);
            mesh.triangles.push([b0, t1, t0]);
        }
        // Caps: their own vertices so the rim stays a hard edge.
        for sign in [1.0f32, -1.0] {
            let normal = Vector3::new(0.0, 0.0, sign);
            let centre = mesh.push_vertex(Vector3::new(0.0, 0.0, sign), normal);
            let rim: Vec<u16> = ring
                .iter()
                .map(|&(c, s)| mesh.push_vertex(Vector3::new(c, s, sign), normal))
                .collect();
            for i in 0..n {
                let (r0, r1) = (rim[i], rim[(i + 1) % n]);
                // The ring runs counter-clockwise seen from +z, so the bottom
                // cap needs the opposite order to face -z.
                if sign > 0.0 {
                    mesh.triangles.push([centre, r0, r1]);
                } else {
                    mesh.triangles.push([centre, r1, r0]);
                }
            }
        }
        mesh
    }

    /// Radius 1 UV sphere.
    fn unit_sphere(stacks: usize, slices: usize) -> Mesh {
        let mut mesh = Mesh::default();
        for j in 0..=stacks {
            let theta = PI * j as f32 / stacks as f32;
            for i in 0..=slices {
                let phi = 2.0 * PI * i as f32 / slices as f32;
                let p = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
                mesh.push_vertex(p, p);
            }
        }
        let row = slices + 1;
        let index = |j: usize, i: usize| (j * row + i) as u16;
        for j in 0..stacks {
            for i in 0..slices {
                let (a, b) = (index(j, i), index(j + 1, i));
                let (c, d) = (index(j + 1, i + 1), index(j, i + 1));
                // The pole rows would produce zero-area triangles; skip them.
                if j + 1 < stacks {
                    mesh.triangles.push([a, b, c]);
                }
                if j > 0 {
                    mesh.triangles.push([a, c, d]);
                }
            }
        }
        mesh
    }
}

/// A mesh vertex after posing and lighting: camera-space position (camera
/// looks down -z) and colour in 0..255.
#[derive(Debug, Clone, Copy, Default)]
struct CamVertex {
    pos: Vector3<f32>,
    color: [f32; 3],
}

impl CamVertex {
    fn lerp(&self, other: &CamVertex, t: f32) -> CamVertex {
        let mut color = [0.0; 3];
        for (k, c) in color.iter_mut().enumerate() {
            *c = self.color[k] + (other.color[k] - self.color[k]) * t;
        }
        CamVertex {
            pos: self.pos + (other.pos - self.pos) * t,
            color,
        }
    }
}

/// Everything about the camera that is fixed for one frame.
#[derive(Debug, Clone, Copy)]
struct Frame {
    eye: Vector3<f32>,
    right: Vector3<f32>,
    up: Vector3<f32>,
    forward: Vector3<f32>,
    /// World-to-camera rotation (rows right, up, -forward).
    world_to_cam: Matrix3<f32>,
    /// Focal length in pixels.
    focal: f32,
    cx: f32,
    cy: f32,
    width: usize,
    height: usize,
    key_light: Vector3<f32>,
    /// The eye is at or below the floor: the floor cannot be an opaque
    /// occluder (it would hide everything), so it is drawn as glass.
    translucent_floor: bool,
}

impl Frame {
    fn new(camera: &Camera, target: Vector3<f32>) -> Frame {
        let (dir, up_hint) = camera.view.eye_direction();
        let eye = target + dir * camera.distance;
        let forward = -dir;
        let right = forward.cross(&up_hint).normalize();
        let up = right.cross(&forward);
        let world_to_cam = Matrix3::from_rows(&[right.transpose(), up.transpose(), -forward.transpose()]);
        let focal = 0.5 * camera.height as f32 / (0.5 * camera.fov_y_deg.to_radians()).tan();
        Frame {
            eye,
            right,
            up,
            forward,
            world_to_cam,
            focal,
            cx: 0.5 * camera.width as f32,
            cy: 0.5 * camera.height as f32,
            width: camera.width,
            height: camera.height,
            key_light: Vector3::from(KEY_LIGHT).normalize(),
            translucent_floor: camera.view == View::Bottom || eye.z <= 0.0,
        }
    }

    /// Un-normalised ray direction through screen point (`px`, `py`). Its
    /// component along `forward` is `focal`, so the point `eye + s * ray` lies
    /// at camera depth `s * focal`, which is what the depth buffer compares.
    fn ray(&self, px: f32, py: f32) -> Vector3<f32> {
        self.forward * self.focal + self.right * (px - self.cx) + self.up * (self.cy - py)
    }

    fn camera_space(&self, world: Vector3<f32>) -> Vector3<f32> {
        self.world_to_cam * (world - self.eye)
    }

    /// Pixel bounds `(x0, x1, y0, y1)` (inclusive) covering the floor
    /// rectangle centred on (`x`, `y`) with half sizes `rx`, `ry`, or the
    /// whole screen if a corner is too close to the camera to project, or
    /// `None` when the rectangle is off screen.
    fn floor_rect_bounds(&self, x: f32, y: f32, rx: f32, ry: f32) -> Option<(usize, usize, usize, usize)> {
        let (mut min_x, mut max_x) = (f32::INFINITY, f32::NEG_INFINITY);
        let (mut min_y, mut max_y) = (f32::INFINITY, f32::NEG_INFINITY);
        for (dx, dy) in [(-rx, -ry), (rx, -ry), (rx, ry), (-rx, ry)] {
            let c = self.camera_space(Vector3::new(x + dx, y + dy, 0.0));
            if -c.z < NEAR {
                return Some((0, self.width - 1, 0, self.height - 1));
            }
            let (sx, sy) = (
                self.cx + self.focal * c.x / -c.z,
                self.cy - self.focal * c.y / -c.z,
            );
            min_x = min_x.min(sx);
            max_x = max_x.max(sx);
            min_y = min_y.min(sy);
            max_y = max_y.max(sy);
        }
        let (x0, x1) = pixel_span(min_x, max_x, self.width)?;
        let (y0, y1) = pixel_span(min_y, max_y, self.height)?;
        Some((x0, x1, y0, y1))
    }
}

/// Indices of the pixels whose centres (i + 0.5) fall in [`lo`, `hi`],
/// clamped to `0..len`, or `None` if there are none (NaN bounds included).
fn pixel_span(lo: f32, hi: f32, len: usize) -> Option<(usize, usize)> {
    let first = (lo - 0.5).ceil().max(0.0);
    let last = (hi - 0.5).floor().min(len as f32 - 1.0);
    // Written so that NaN compares false and yields None.
    if first <= last {
        Some((first as usize, last as usize))
    } else {
        None
    }
}

/// Scale that maps the unit mesh onto the shape, or `None` if the primitive
/// must be skipped (non-finite or negative size, non-finite pose).
fn primitive_scale(prim: &Primitive) -> Option<Vector3<f32>> {
    let scale = match prim.shape {
        Shape::Box { half_extents } => half_extents,
        Shape::Cylinder { radius, half_height } => Vector3::new(radius, radius, half_height),
        Shape::Sphere { radius } => Vector3::repeat(radius),
    };
    let pose_ok = prim.pose.translation.vector.iter().all(|v| v.is_finite())
        && prim.pose.rotation.coords.iter().all(|v| v.is_finite());
    let scale_ok = scale.iter().all(|s| s.is_finite() && *s >= 0.0);
    (pose_ok && scale_ok).then_some(scale)
}

/// Borrowed per-frame render targets.
struct Targets<'a> {
    depth: &'a mut [f32],
    color: &'a mut [u8],
}

/// Software renderer holding the unit meshes and per-pixel scratch buffers.
///
/// Create one per environment and reuse it: buffers are allocated on the
/// first frame (and again only when the image size changes), so steady-state
/// rendering does not allocate. Colour is written straight into the caller's
/// output buffer, so no internal colour buffer or copy is needed. Not shared
/// between threads while rendering (`render` takes `&mut self`), but it is
/// `Send`, so each worker can own one.
#[derive(Clone)]
pub struct Renderer {
    unit_box: Mesh,
    unit_cylinder: Mesh,
    unit_sphere: Mesh,
    coarse_cylinder: Mesh,
    coarse_sphere: Mesh,
    /// 1/(camera depth) per pixel; 0 means nothing drawn (infinitely far).
    depth: Vec<f32>,
    /// Blob-shadow darkness per pixel. Kept all-zero between frames: the
    /// floor pass resets each entry as it consumes it.
    shadow: Vec<f32>,
    /// Posed and lit vertices of the primitive being drawn.
    vertices: Vec<CamVertex>,
    /// Three image rows of planar floats for the floor passes.
    row_scratch: Vec<f32>,
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

impl fmt::Debug for Renderer {
    // By hand: a derived Debug would dump every pixel of the scratch buffers.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Renderer")
            .field("buffered_pixels", &self.depth.len())
            .finish_non_exhaustive()
    }
}

impl Renderer {
    /// Builds the unit meshes; pixel buffers are allocated lazily by the
    /// first [`Renderer::render`] call.
    pub fn new() -> Self {
        Renderer {
            unit_box: Mesh::unit_box(),
            unit_cylinder: Mesh::unit_cylinder(CYLINDER_SEGMENTS),
            unit_sphere: Mesh::unit_sphere(SPHERE_STACKS, SPHERE_SLICES),
            coarse_cylinder: Mesh::unit_cylinder(COARSE_CYLINDER_SEGMENTS),
            coarse_sphere: Mesh::unit_sphere(COARSE_SPHERE_STACKS, COARSE_SPHERE_SLICES),
            depth: Vec::new(),
            shadow: Vec::new(),
            vertices: Vec::new(),
            row_scratch: Vec::new(),
        }
    }

    /// Draws `primitives` (world frame, z up, metres) seen by `camera` aimed
    /// at `target` (normally the trunk centre) into `out`.
    ///
    /// The scene is a floor at z = 0 with a 0.1 m / 0.5 m grid that fades
    /// into the horizon, a sky gradient, blob shadows under primitives near
    /// the floor, and the primitives with Lambert + ambient shading from one
    /// directional light (plus a weak headlight). `out` receives
    /// `height * width * 3` RGB bytes, row-major, top row first, and must
    /// have exactly that length. Every pixel is overwritten. Invalid
    /// primitives are skipped (see [`Primitive`]); an invalid camera, target
    /// or buffer returns an error and leaves `out` untouched.
    pub fn render(
        &mut self,
        camera: &Camera,
        target: Point3<f32>,
        primitives: &[Primitive],
        out: &mut [u8],
    ) -> Result<()> {
        validate(camera, &target, out.len())?;
        let pixels = camera.width * camera.height;
        if self.depth.len() != pixels {
            self.depth.resize(pixels, 0.0);
            self.shadow.resize(pixels, 0.0);
            // The shadow buffer must start all-zero; after a resize old
            // entries would land on different pixels anyway.
            self.shadow.fill(0.0);
        }
        self.row_scratch.resize(3 * camera.width, 0.0);
        let frame = Frame::new(camera, target.coords);

        if !frame.translucent_floor {
            splat_blob_shadows(&frame, primitives, &mut self.shadow);
        }
        draw_background(
            &frame,
            &mut self.depth,
            &mut self.shadow,
            &mut self.row_scratch,
            out,
        );

        let mut targets = Targets {
            depth: &mut self.depth,
            color: out,
        };
        for prim in primitives {
            let Some(scale) = primitive_scale(prim) else {
                continue;
            };
            // Projected radius of the bounding sphere, for the mesh LOD; a
            // primitive around or behind the eye counts as large.
            let depth = -frame.camera_space(prim.pose.translation.vector).z;
            let radius_px = frame.focal * scale.norm() / depth;
            let coarse = depth > 0.0 && radius_px < COARSE_BELOW_PX;
            let mesh = match (prim.shape, coarse) {
                (Shape::Box { .. }, _) => &self.unit_box,
                (Shape::Cylinder { .. }, false) => &self.unit_cylinder,
                (Shape::Cylinder { .. }, true) => &self.coarse_cylinder,
                (Shape::Sphere { .. }, false) => &self.unit_sphere,
                (Shape::Sphere { .. }, true) => &self.coarse_sphere,
            };
            draw_mesh(&frame, mesh, prim, scale, &mut self.vertices, &mut targets);
        }

        if frame.translucent_floor {
            draw_glass_floor(&frame, targets.depth, &mut self.row_scratch, targets.color);
        }
        Ok(())
    }
}

fn validate(camera: &Camera, target: &Point3<f32>, out_len: usize) -> Result<()> {
    let (width, height) = (camera.width, camera.height);
    camera.check_size()?;
    let invalid = |field: &str, value: f32, expected: &str| Error::OutOfRange {
        name: format!("camera {field}"),
        expected: expected.into(),
        got: value.to_string(),
    };
    if !(camera.distance.is_finite() && camera.distance > 0.0) {
        return Err(invalid(
            "distance",
            camera.distance,
            "a finite distance > 0 in metres",
        ));
    }
    if !(camera.fov_y_deg.is_finite() && camera.fov_y_deg > 0.0 && camera.fov_y_deg < 180.0) {
        return Err(invalid(
            "fov_y_deg",
            camera.fov_y_deg,
            "a finite angle strictly between 0 and 180 degrees",
        ));
    }
    if !target.coords.iter().all(|v| v.is_finite()) {
        // The target is the trunk: a non-finite one is a diverged simulation.
        return Err(Error::Physics(format!(
            "camera target {:?} is not finite (the simulation diverged); expected finite world \
             coordinates in metres",
            [target.x, target.y, target.z]
        )));
    }
    let expected = width * height * 3;
    if out_len != expected {
        return Err(Error::Shape {
            name: "output buffer".into(),
            expected: format!("{expected} bytes (a {width}x{height} RGB image, height * width * 3)"),
            got: format!("{out_len} bytes"),
        });
    }
    Ok(())
}

/// Poses, lights, culls, clips and rasterises one primitive.
fn draw_mesh(
    frame: &Frame,
    mesh: &Mesh,
    prim: &Primitive,
    scale: Vector3<f32>,
    vertices: &mut Vec<CamVertex>,
    targets: &mut Targets<'_>,
) {
    let rotation = *prim.pose.rotation.to_rotation_matrix().matrix();
    let centre_cam = frame.camera_space(prim.pose.translation.vector);

    // Bounding-sphere cull: |S v| <= |s| for every unit-mesh vertex v.
    let radius = scale.norm();
    if !frustum_may_contain(frame, centre_cam, radius) {
        return;
    }

    let model_to_cam = frame.world_to_cam * rotation * Matrix3::from_diagonal(&scale);
    // Normals transform by the inverse transpose of the scale; the cofactor
    // diag(sy*sz, sx*sz, sx*sy) is that up to a positive factor and stays
    // finite when a size is zero.
    let normal_to_world = rotation
        * Matrix3::from_diagonal(&Vector3::new(
            scale.y * scale.z,
            scale.x * scale.z,
            scale.x * scale.y,
        ));
    let to_camera = -frame.forward;
    let base = prim.color.map(f32::from);

    vertices.clear();
    vertices.extend(mesh.positions.iter().zip(&mesh.normals).map(|(p, n)| {
        let world_normal = normal_to_world * n;
        let len = world_normal.norm();
        // A zero-area face (zero-size shape) has no meaningful normal; any
        // unit vector will do because it covers no pixels.
        let n = if len > 0.0 {
            world_normal / len
        } else {
            Vector3::z()
        };
        let light = AMBIENT
            + SKY_AMBIENT * n.z
            + KEY * n.dot(&frame.key_light).max(0.0)
            + HEADLIGHT * n.dot(&to_camera).max(0.0);
        CamVertex {
            pos: model_to_cam * p + centre_cam,
            color: base.map(|c| c * light),
        }
    }));

    for tri in &mesh.triangles {
        let a = vertices[usize::from(tri[0])];
        let b = vertices[usize::from(tri[1])];
        let c = vertices[usize::from(tri[2])];
        // Back-face test in camera space (eye at the origin): exact under
        // perspective and done before the cost of clipping and projecting.
        let normal = (b.pos - a.pos).cross(&(c.pos - a.pos));
        if normal.dot(&a.pos) >= 0.0 {
            continue;
        }
        clip_and_raster(frame, targets, [a, b, c]);
    }
}

/// False only if the sphere is certainly outside the view frustum.
fn frustum_may_contain(frame: &Frame, c: Vector3<f32>, radius: f32) -> bool {
    // Camera looks down -z; depth is -z.
    if -c.z + radius < NEAR {
        return false;
    }
    // Side planes through the eye; (focal, cx) etc. are their unnormalised
    // normals in the (x, -z) and (y, -z) planes.
    let side = |lateral: f32, half: f32| {
        let norm = (frame.focal * frame.focal + half * half).sqrt();
        (lateral.abs() * frame.focal + c.z * half) / norm <= radius
    };
    // NaN (overflowing sizes) fails these tests and the primitive is skipped.
    side(c.x, frame.cx) && side(c.y, frame.cy)
}

/// Clips a triangle against the near plane (Sutherland-Hodgman, one plane)
/// and rasterises the resulting triangle fan.
fn clip_and_raster(frame: &Frame, targets: &mut Targets<'_>, tri: [CamVertex; 3]) {
    let dist = tri.map(|v| -v.pos.z - NEAR);
    let inside = dist.map(|d| d >= 0.0);
    if inside.iter().all(|&i| i) {
        raster_triangle(frame, targets, &tri[0], &tri[1], &tri[2]);
        return;
    }
    if !inside.iter().any(|&i| i) {
        return;
    }
    // One plane cuts a triangle into at most a quad.
    let mut poly = [CamVertex::default(); 4];
    let mut n = 0;
    for i in 0..3 {
        let j = (i + 1) % 3;
        if inside[i] {
            poly[n] = tri[i];
            n += 1;
        }
        if inside[i] != inside[j] {
            let t = dist[i] / (dist[i] - dist[j]);
            poly[n] = tri[i].lerp(&tri[j], t);
            n += 1;
        }
    }
    for k in 1..n.saturating_sub(1) {
        raster_triangle(frame, targets, &poly[0], &poly[k], &poly[k + 1]);
    }
}

/// Linear screen-space gradient (d/dx, d/dy) of a quantity with values `v`
/// at the projected vertices; `dx`/`dy` are vertex 1 and 2 minus vertex 0.
fn gradient(v: [f32; 3], dx: [f32; 2], dy: [f32; 2], inv_area: f32) -> (f32, f32) {
    let (d1, d2) = (v[1] - v[0], v[2] - v[0]);
    (
        (d1 * dy[1] - d2 * dy[0]) * inv_area,
        (d2 * dx[0] - d1 * dx[1]) * inv_area,
    )
}

/// Rasterises one triangle whose vertices are all in front of the near
/// plane, with a depth test on 1/w and perspective-correct colour.
fn raster_triangle(frame: &Frame, targets: &mut Targets<'_>, v0: &CamVertex, v1: &CamVertex, v2: &CamVertex) {
    let verts = [v0, v1, v2];
    let iw = verts.map(|v| 1.0 / -v.pos.z);
    let sx = [0, 1, 2].map(|k| frame.cx + frame.focal * verts[k].pos.x * iw[k]);
    let sy = [0, 1, 2].map(|k| frame.cy - frame.focal * verts[k].pos.y * iw[k]);

    let dx = [sx[1] - sx[0], sx[2] - sx[0]];
    let dy = [sy[1] - sy[0], sy[2] - sy[0]];
    let area = dx[0] * dy[1] - dx[1] * dy[0];
    // Also rejects NaN/inf from overflowing coordinates.
    if !(area.abs() > 1e-12 && area.is_finite()) {
        return;
    }
    let Some((x0, x1)) = pixel_span(
        sx[0].min(sx[1]).min(sx[2]),
        sx[0].max(sx[1]).max(sx[2]),
        frame.width,
    ) else {
        return;
    };
    let Some((y0, y1)) = pixel_span(
        sy[0].min(sy[1]).min(sy[2]),
        sy[0].max(sy[1]).max(sy[2]),
        frame.height,
    ) else {
        return;
    };
    let inv_area = 1.0 / area;

    // Everything interpolated is affine in screen space: barycentrics of
    // vertices 1 and 2, 1/w, and colour/w (divided by 1/w per pixel, which is
    // what makes the colour perspective-correct).
    let planes = [
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        iw,
        [0, 1, 2].map(|k| verts[k].color[0] * iw[k]),
        [0, 1, 2].map(|k| verts[k].color[1] * iw[k]),
        [0, 1, 2].map(|k| verts[k].color[2] * iw[k]),
    ];
    let grads = planes.map(|p| gradient(p, dx, dy, inv_area));
    let width = frame.width;

    for y in y0..=y1 {
        let py = y as f32 + 0.5 - sy[0];
        let px = x0 as f32 + 0.5 - sx[0];
        // Row start from the plane equations (not accumulated across rows),
        // so error cannot build up down tall triangles.
        let mut val = [0usize, 1, 2, 3, 4, 5].map(|k| planes[k][0] + grads[k].0 * px + grads[k].1 * py);
        let step = grads.map(|g| g.0);
        let row = y * width;
        let depth_row = &mut targets.depth[row + x0..=row + x1];
        let color_row = &mut targets.color[(row + x0) * 3..(row + x1 + 1) * 3];
        for (z, rgb) in depth_row.iter_mut().zip(color_row.chunks_exact_mut(3)) {
            let (b1, b2) = (val[0], val[1]);
            if b1 >= -EDGE_EPS && b2 >= -EDGE_EPS && 1.0 - b1 - b2 >= -EDGE_EPS && val[2] > *z {
                *z = val[2];
                let w = 1.0 / val[2];
                rgb[0] = to_byte(val[3] * w);
                rgb[1] = to_byte(val[4] * w);
                rgb[2] = to_byte(val[5] * w);
            }
            for (v, s) in val.iter_mut().zip(&step) {
                *v += s;
            }
        }
    }
}

fn to_byte(v: f32) -> u8 {
    // Adding 2^23 to a value in 0..=255 leaves round(v) in the low mantissa
    // bits; this beats `as u8`, whose saturating conversion was the single
    // most expensive line of the floor pass. `max` also maps NaN to 0.
    const ROUNDER: f32 = 8_388_608.0;
    (min(max(v, 0.0), 255.0) + ROUNDER).to_bits() as u8
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

fn smoothstep(lo: f32, hi: f32, x: f32) -> f32 {
    // Multiply by the reciprocal: with constant bounds it folds to a
    // constant, whereas a division would stay a division in the pixel loop.
    let t = saturate((x - lo) * (1.0 / (hi - lo)));
    t * t * (3.0 - 2.0 * t)
}

// Plain-comparison min/max/clamp for the per-pixel floor code: `f32::max`
// and `f32::clamp` carry NaN-propagation fix-ups that cost several extra
// instructions each on x86-64, and the floor pass calls them dozens of times
// per pixel. These return the bound for NaN, which is what we want anyway.
fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

fn saturate(x: f32) -> f32 {
    min(max(x, 0.0), 1.0)
}

/// Distance from `x` to the nearest integer: a triangle wave in 0..=0.5.
///
/// Rounds by adding and subtracting 1.5 * 2^23 (exact for |x| < 2^22),
/// because `f32::round`/`floor` are libm calls on baseline x86-64 and were
/// the bulk of the floor pass. Past 2^22 grid cells the floor is far beyond
/// the fog, and the result stays finite.
fn tri(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    (x - ((x + MAGIC) - MAGIC)).abs()
}

/// Fraction of a pixel covered by grid lines at the integers of `u`, each
/// `half_width` wide, for a pixel footprint `footprint` along u (all in grid
/// cells; `inv_footprint` = 1 / `footprint`). Box-filtered so lines neither
/// shimmer nor vanish; once a pixel spans a good part of a cell it returns
/// the average coverage, which removes moire towards the horizon.
fn line_coverage(u: f32, half_width: f32, footprint: f32, inv_footprint: f32) -> f32 {
    let visible_half = max(half_width, 0.5 * footprint);
    let coverage =
        saturate(0.5 + (visible_half - tri(u)) * inv_footprint) * min(2.0 * half_width * inv_footprint, 1.0);
    coverage + (2.0 * half_width - coverage) * smoothstep(0.25, 0.75, footprint)
}

/// Box-filtered +-1 square wave that is +1 on even and -1 on odd unit cells,
/// averaged over `inv_width`^-1 cells around `u` (the antiderivative of the
/// square wave is a triangle wave, differenced across the footprint).
fn filtered_parity(u: f32, half_width: f32, inv_width: f32) -> f32 {
    2.0 * (tri(0.5 * (u + half_width)) - tri(0.5 * (u - half_width))) * inv_width
}

/// Grid line coverage in 0..1 at floor point (`x`, `y`) for pixel
/// footprints (`fw_x`, `fw_y`) and their reciprocals (metres): (minor,
/// major).
fn grid_lines(x: f32, y: f32, fw: (f32, f32), inv: (f32, f32)) -> (f32, f32) {
    let minor = |u: f32, fw: f32, inv: f32| {
        let k = 1.0 / MINOR_SPACING;
        line_coverage(u * k, MINOR_HALF_WIDTH * k, fw * k, inv * MINOR_SPACING)
    };
    let major = |u: f32, fw: f32, inv: f32| {
        let k = 1.0 / MAJOR_SPACING;
        line_coverage(u * k, MAJOR_HALF_WIDTH * k, fw * k, inv * MAJOR_SPACING)
    };
    (
        max(minor(x, fw.0, inv.0), minor(y, fw.1, inv.1)),
        max(major(x, fw.0, inv.0), major(y, fw.1, inv.1)),
    )
}

/// Clamped pixel footprints and their reciprocals (so each pixel pays for
/// only these two divisions).
fn footprints(fw_x: f32, fw_y: f32) -> ((f32, f32), (f32, f32)) {
    let fw = (max(fw_x, 1e-5), max(fw_y, 1e-5));
    (fw, (1.0 / fw.0, 1.0 / fw.1))
}

/// Floor colour at (`x`, `y`) before fog and shadow; `fw_*` is the pixel
/// footprint along each axis in metres.
fn floor_color(x: f32, y: f32, fw_x: f32, fw_y: f32) -> [f32; 3] {
    let (fw, inv) = footprints(fw_x, fw_y);
    // Checker of MAJOR_SPACING tiles, filtered per axis so it greys out
    // smoothly into the mean tone instead of aliasing.
    let k = 1.0 / MAJOR_SPACING;
    let px = filtered_parity(x * k, 0.5 * fw.0 * k, inv.0 * MAJOR_SPACING);
    let py = filtered_parity(y * k, 0.5 * fw.1 * k, inv.1 * MAJOR_SPACING);
    let base = mix(FLOOR_A, FLOOR_B, 0.5 - 0.5 * px * py);
    let (minor, major) = grid_lines(x, y, fw, inv);
    let c = mix(base, MINOR_LINE, minor);
    mix(c, MAJOR_LINE, major)
}

fn sky_color(d: &Vector3<f32>) -> [f32; 3] {
    let elevation = d.z / d.norm();
    // 1 - (1 - e)^3 rises quickly off the horizon like sqrt(e), minus the
    // second square root per sky pixel.
    let ramp = |e: f32| 1.0 - (1.0 - e) * (1.0 - e) * (1.0 - e);
    if elevation >= 0.0 {
        mix(SKY_HORIZON, SKY_ZENITH, ramp(elevation))
    } else {
        mix(SKY_HORIZON, UNDERGROUND, ramp(-elevation))
    }
}

/// Per-row floor geometry. Every view keeps `right` horizontal (no roll), so
/// along one image row the ray's z component is constant: the floor distance,
/// fog and depth are per-row constants, and the floor point and its pixel
/// footprint are affine in the column. Hoisting that out of the pixel loop
/// is what keeps the full-screen floor pass cheap.
struct FloorRow {
    /// Camera depth of the floor along this row.
    dist: f32,
    /// Floor point under column 0, and its change per column.
    hit: (f32, f32),
    hit_step: (f32, f32),
    /// Footprint terms: |step| per column is constant, the row-direction
    /// term `b0 + c * b_step` varies with the column `c`.
    b0: (f32, f32),
    b_step: (f32, f32),
}

impl FloorRow {
    /// Floor geometry of image row `row`, or `None` if its rays never meet
    /// the floor in front of the eye.
    fn new(frame: &Frame, row: usize) -> Option<FloorRow> {
        let (e, r, u) = (frame.eye, frame.right, frame.up);
        let d = frame.ray(0.5, row as f32 + 0.5);
        let inv_dz = 1.0 / d.z;
        let s = -e.z * inv_dz;
        // s > 0 and finite: the ray crosses z = 0 ahead of the eye (false for
        // horizontal rows, NaN and an eye exactly on the floor).
        if !(s > 0.0 && s.is_finite()) {
            return None;
        }
        // With the floor point P = eye + s d and s = -ez / dz, differentiating
        // by the screen coordinates gives dP/dpx = s (right - d right.z / dz)
        // = s right (right.z = 0) and dP/dpy = s (d up.z / dz - up); the
        // footprint is their |x| and |y| sums, like a shader's `fwidth`.
        let ky = u.z * inv_dz;
        Some(FloorRow {
            dist: s * frame.focal,
            hit: (e.x + s * d.x, e.y + s * d.y),
            hit_step: (s * r.x, s * r.y),
            b0: (s * (d.x * ky - u.x), s * (d.y * ky - u.y)),
            b_step: (s * r.x * ky, s * r.y * ky),
        })
    }

    /// Floor point and footprint (x, y, fw_x, fw_y) under column `col`.
    fn at(&self, col: usize) -> (f32, f32, f32, f32) {
        // Via i32: usize-to-f32 has no SIMD instruction and would stop the
        // floor loop from vectorising; widths are far below i32::MAX.
        let c = col as i32 as f32;
        (
            self.hit.0 + c * self.hit_step.0,
            self.hit.1 + c * self.hit_step.1,
            self.hit_step.0.abs() + (self.b0.0 + c * self.b_step.0).abs(),
            self.hit_step.1.abs() + (self.b0.1 + c * self.b_step.1).abs(),
        )
    }
}

fn fill_rgb(out: &mut [u8], color: [f32; 3]) {
    let bytes = color.map(to_byte);
    for rgb in out.chunks_exact_mut(3) {
        rgb.copy_from_slice(&bytes);
    }
}

/// Fills every pixel with floor or sky colour and seeds the depth buffer
/// with the opaque floor's 1/w (0 for sky and for the glass floor). Also
/// resets the shadow buffer to zero as it consumes it. `scratch` holds at
/// least three image rows of f32.
fn draw_background(
    frame: &Frame,
    depth: &mut [f32],
    shadow: &mut [f32],
    scratch: &mut [f32],
    out: &mut [u8],
) {
    debug_assert!(frame.right.z.abs() < 1e-6, "views must not roll");
    let w = frame.width;
    for row in 0..frame.height {
        let range = row * w..(row + 1) * w;
        let depth_row = &mut depth[range.clone()];
        let shadow_row = &mut shadow[range.clone()];
        let out_row = &mut out[range.start * 3..range.end * 3];
        let floor = FloorRow::new(frame, row).filter(|_| !frame.translucent_floor);
        let Some(floor) = floor else {
            // Sky: the gradient is taken per row at the image centre, i.e.
            // horizontal bands, which reads the same and is much cheaper.
            fill_rgb(out_row, sky_color(&frame.ray(frame.cx, row as f32 + 0.5)));
            depth_row.fill(0.0);
            shadow_row.fill(0.0);
            continue;
        };
        // The floor still occludes where it is fogged out (e.g. a primitive
        // below z = 0). It is pushed back by a hair so geometry lying in the
        // plane z = 0 (a terrain slab's top face) wins instead of z-fighting.
        depth_row.fill(FLOOR_DEPTH_BIAS / floor.dist);
        if floor.dist >= FOG_END {
            fill_rgb(out_row, SKY_HORIZON);
            shadow_row.fill(0.0);
            continue;
        }
        let fog = smoothstep(FOG_START, FOG_END, floor.dist);
        // Shade into planar f32 rows first: that loop has no interleaved
        // byte stores or branches, so the compiler vectorises it (about 3x
        // faster than shading straight into the RGB bytes).
        let (reds, rest) = scratch.split_at_mut(w);
        let (greens, blues) = rest.split_at_mut(w);
        let planes = reds.iter_mut().zip(greens.iter_mut()).zip(blues.iter_mut());
        for (col, (((r, g), b), dark)) in planes.zip(shadow_row.iter_mut()).enumerate() {
            let (x, y, fw_x, fw_y) = floor.at(col);
            let light = 1.0 - *dark;
            *dark = 0.0;
            let lit = floor_color(x, y, fw_x, fw_y).map(|c| c * light);
            let c = mix(lit, SKY_HORIZON, fog);
            (*r, *g, *b) = (c[0], c[1], c[2]);
        }
        let planes = reds.iter().zip(greens.iter()).zip(blues.iter());
        for (rgb, ((r, g), b)) in out_row.chunks_exact_mut(3).zip(planes) {
            rgb[0] = to_byte(*r);
            rgb[1] = to_byte(*g);
            rgb[2] = to_byte(*b);
        }
    }
}

/// Accumulates (by maximum, so overlapping blobs don't over-darken) a soft
/// elliptical shadow on the floor under each primitive that is near it.
fn splat_blob_shadows(frame: &Frame, primitives: &[Primitive], shadow: &mut [f32]) {
    let e = frame.eye;
    for prim in primitives {
        let Some(scale) = primitive_scale(prim) else {
            continue;
        };
        let rotation = prim.pose.rotation.to_rotation_matrix();
        // Half extents of the world-axis-aligned box around the shape.
        let extent = rotation.matrix().abs() * scale;
        let c = prim.pose.translation.vector;
        let (bottom, top) = (c.z - extent.z, c.z + extent.z);
        if top < 0.0 || bottom > SHADOW_MAX_HEIGHT {
            continue;
        }
        let height = bottom.max(0.0);
        let strength = SHADOW_STRENGTH * (1.0 - height / SHADOW_MAX_HEIGHT);
        // Higher objects cast wider, softer blobs (a crude penumbra).
        let grow = 0.01 + 0.3 * height;
        let (rx, ry) = (extent.x + grow, extent.y + grow);
        let Some((x0, x1, y0, y1)) = frame.floor_rect_bounds(c.x, c.y, rx, ry) else {
            continue;
        };
        for row in y0..=y1 {
            let mut d = frame.ray(x0 as f32 + 0.5, row as f32 + 0.5);
            for dark in &mut shadow[row * frame.width + x0..=row * frame.width + x1] {
                if d.z < 0.0 {
                    let s = -e.z / d.z;
                    let qx = (e.x + s * d.x - c.x) / rx;
                    let qy = (e.y + s * d.y - c.y) / ry;
                    let q = qx * qx + qy * qy;
                    if q < 1.0 {
                        let v = strength * (1.0 - q) * (1.0 - q);
                        *dark = dark.max(v);
                    }
                }
                d += frame.right;
            }
        }
    }
}

/// Blends the floor as translucent glass over the finished image, for
/// cameras at or below z = 0: wherever the floor is nearer than what was
/// drawn, it tints the pixel and adds its grid lines. `scratch` holds at
/// least two image rows of f32.
fn draw_glass_floor(frame: &Frame, depth: &[f32], scratch: &mut [f32], out: &mut [u8]) {
    let w = frame.width;
    for row in 0..frame.height {
        let Some(floor) = FloorRow::new(frame, row) else {
            continue;
        };
        if floor.dist >= FOG_END {
            continue;
        }
        let floor_depth = 1.0 / floor.dist;
        let visible = 1.0 - smoothstep(FOG_START, FOG_END, floor.dist);
        // Grid coverage into planar rows first so that loop vectorises (see
        // `draw_background`), then a simple blend per pixel.
        let (minors, rest) = scratch.split_at_mut(w);
        let majors = &mut rest[..w];
        for (col, (minor, major)) in minors.iter_mut().zip(majors.iter_mut()).enumerate() {
            let (x, y, fw_x, fw_y) = floor.at(col);
            let (fw, inv) = footprints(fw_x, fw_y);
            (*minor, *major) = grid_lines(x, y, fw, inv);
        }
        let range = row * w..(row + 1) * w;
        let pixels = depth[range.clone()]
            .iter()
            .zip(out[range.start * 3..range.end * 3].chunks_exact_mut(3))
            .zip(minors.iter().zip(majors.iter()));
        for ((z, rgb), (minor, major)) in pixels {
            // Geometry in front of the glass (below the floor, seen from
            // below) is not tinted.
            if floor_depth <= *z {
                continue;
            }
            let src = [f32::from(rgb[0]), f32::from(rgb[1]), f32::from(rgb[2])];
            let tinted = mix(src, FLOOR_A, 0.1 * visible);
            let lined = mix(tinted, MINOR_LINE, 0.7 * minor * visible);
            let c = mix(lined, MAJOR_LINE, 0.8 * major * visible);
            rgb[0] = to_byte(c[0]);
            rgb[1] = to_byte(c[1]);
            rgb[2] = to_byte(c[2]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    const RED: [u8; 3] = [230, 20, 20];
    const BLUE: [u8; 3] = [20, 40, 230];

    fn small_camera(view: View) -> Camera {
        Camera {
            view,
            width: 160,
            height: 120,
            ..Camera::default()
        }
    }

    fn cube(at: [f32; 3], half: f32, color: [u8; 3]) -> Primitive {
        Primitive {
            shape: Shape::Box {
                half_extents: Vector3::repeat(half),
            },
            pose: Isometry3::translation(at[0], at[1], at[2]),
            color,
        }
    }

    fn render(camera: &Camera, target: [f32; 3], prims: &[Primitive]) -> Vec<u8> {
        let mut out = vec![0u8; camera.width * camera.height * 3];
        Renderer::new()
            .render(camera, Point3::from(target), prims, &mut out)
            .expect("render");
        out
    }

    fn is_red(p: &[u8]) -> bool {
        p[0] > 60 && u16::from(p[1]) * 2 < u16::from(p[0]) && u16::from(p[2]) * 2 < u16::from(p[0])
    }

    fn is_blue(p: &[u8]) -> bool {
        p[2] > 60 && u16::from(p[0]) * 2 < u16::from(p[2]) && u16::from(p[1]) * 2 < u16::from(p[2])
    }

    /// (count, mean x, mean y) of the pixels matching `pred`.
    fn centroid(img: &[u8], width: usize, pred: fn(&[u8]) -> bool) -> (usize, f32, f32) {
        let (mut n, mut sx, mut sy) = (0usize, 0.0f32, 0.0f32);
        for (i, p) in img.chunks_exact(3).enumerate() {
            if pred(p) {
                n += 1;
                sx += (i % width) as f32;
                sy += (i / width) as f32;
            }
        }
        (n, sx / n.max(1) as f32, sy / n.max(1) as f32)
    }

    fn pixel(img: &[u8], width: usize, x: usize, y: usize) -> &[u8] {
        &img[(y * width + x) * 3..(y * width + x) * 3 + 3]
    }

    #[test]
    fn output_is_hxwx3_and_not_blank() {
        let cam = small_camera(View::Follow);
        let target = [0.0, 0.0, 0.28];
        let prims = [
            cube([0.0, 0.0, 0.28], 0.1, RED),
            Primitive {
                shape: Shape::Sphere { radius: 0.05 },
                pose: Isometry3::translation(0.15, 0.1, 0.05),
                color: [40, 40, 40],
            },
            Primitive {
                shape: Shape::Cylinder {
                    radius: 0.03,
                    half_height: 0.1,
                },
                pose: Isometry3::translation(-0.15, 0.1, 0.1),
                color: [40, 200, 40],
            },
        ];
        let img = render(&cam, target, &prims);
        assert_eq!(img.len(), 120 * 160 * 3);
        let distinct: std::collections::HashSet<&[u8]> = img.chunks_exact(3).collect();
        assert!(distinct.len() > 200, "only {} distinct colours", distinct.len());

        let empty = render(&cam, target, &[]);
        let differing = img
            .chunks_exact(3)
            .zip(empty.chunks_exact(3))
            .filter(|(a, b)| a != b)
            .count();
        assert!(differing > 500, "robot changed only {differing} pixels");
        let (reds, _, _) = centroid(&img, cam.width, is_red);
        assert!(reds > 300, "only {reds} red pixels");
        // The background itself must not look like the robot colour.
        assert_eq!(centroid(&empty, cam.width, is_red).0, 0);
    }

    #[test]
    fn moving_a_box_moves_its_pixels() {
        // Side view from +y: world +x is image left, world +z is image up.
        let cam = small_camera(View::Side);
        let target = [0.0, 0.0, 0.3];
        let (n0, x0, y0) = centroid(
            &render(&cam, target, &[cube([0.0, 0.0, 0.3], 0.05, RED)]),
            cam.width,
            is_red,
        );
        let (n1, x1, _) = centroid(
            &render(&cam, target, &[cube([0.15, 0.0, 0.3], 0.05, RED)]),
            cam.width,
            is_red,
        );
        let (n2, _, y2) = centroid(
            &render(&cam, target, &[cube([0.0, 0.0, 0.45], 0.05, RED)]),
            cam.width,
            is_red,
        );
        assert!(n0 > 100 && n1 > 100 && n2 > 100, "{n0} {n1} {n2}");
        assert!(x1 < x0 - 10.0, "+x should move left: {x0} -> {x1}");
        assert!(y2 < y0 - 10.0, "+z should move up: {y0} -> {y2}");

        // Front view from +x: world +y is image right.
        let cam = small_camera(View::Front);
        let (_, xa, _) = centroid(
            &render(&cam, target, &[cube([0.0, 0.0, 0.3], 0.05, RED)]),
            cam.width,
            is_red,
        );
        let (_, xb, _) = centroid(
            &render(&cam, target, &[cube([0.0, 0.15, 0.3], 0.05, RED)]),
            cam.width,
            is_red,
        );
        assert!(xb > xa + 10.0, "+y should move right in Front: {xa} -> {xb}");
    }

    #[test]
    fn nearer_box_occludes_farther_regardless_of_order() {
        // Side camera sits at +y; the red box is between it and the blue one.
        let cam = small_camera(View::Side);
        let target = [0.0, 0.0, 0.3];
        let near = cube([0.0, 0.3, 0.3], 0.05, RED);
        let far = cube([0.0, -0.3, 0.3], 0.2, BLUE);
        for prims in [[near, far], [far, near]] {
            let img = render(&cam, target, &prims);
            let (reds, rx, ry) = centroid(&img, cam.width, is_red);
            let (blues, _, _) = centroid(&img, cam.width, is_blue);
            assert!(reds > 100 && blues > 100, "{reds} red, {blues} blue");
            let p = pixel(&img, cam.width, rx as usize, ry as usize);
            assert!(is_red(p), "centre of the near box shows {p:?}");
        }
    }

    #[test]
    fn every_view_shows_a_box_at_the_target() {
        let target = [0.3, -0.2, 0.28];
        for view in View::ALL {
            let cam = small_camera(view);
            let img = render(&cam, target, &[cube(target, 0.1, RED)]);
            let (n, x, y) = centroid(&img, cam.width, is_red);
            assert!(n > 500, "{view:?}: only {n} box pixels");
            // Aimed at the target, so the box is near the image centre.
            assert!(
                (x - 80.0).abs() < 15.0 && (y - 60.0).abs() < 15.0,
                "{view:?}: {x},{y}"
            );
        }
    }

    #[test]
    fn geometry_flush_with_the_floor_does_not_z_fight() {
        // A slab whose top face is exactly the plane z = 0.
        let slab = Primitive {
            shape: Shape::Box {
                half_extents: Vector3::new(0.3, 0.3, 0.05),
            },
            pose: Isometry3::translation(0.0, 0.0, -0.05),
            color: RED,
        };
        for view in [View::Top, View::Follow] {
            let cam = small_camera(view);
            let img = render(&cam, [0.0, 0.0, 0.0], &[slab]);
            for y in 50..70 {
                for x in 70..90 {
                    let p = pixel(&img, cam.width, x, y);
                    assert!(is_red(p), "{view:?} ({x},{y}) = {p:?}");
                }
            }
        }
    }

    #[test]
    fn bottom_view_sees_feet_through_the_floor() {
        // Foot spheres resting on the floor, trunk above: seen from below
        // the feet must not be hidden by the floor.
        let cam = small_camera(View::Bottom);
        let foot = Primitive {
            shape: Shape::Sphere { radius: 0.03 },
            pose: Isometry3::translation(0.15, 0.1, 0.03),
            color: RED,
        };
        let img = render(&cam, [0.0, 0.0, 0.28], &[foot]);
        assert!(centroid(&img, cam.width, is_red).0 > 20);
    }

    #[test]
    fn floor_hides_geometry_below_it() {
        let cam = small_camera(View::Follow);
        let img = render(&cam, [0.0, 0.0, 0.28], &[cube([0.0, 0.0, -0.3], 0.1, RED)]);
        assert_eq!(centroid(&img, cam.width, is_red).0, 0);
    }

    #[test]
    fn buffer_and_camera_errors() {
        let mut r = Renderer::new();
        let cam = small_camera(View::Follow);
        let target = Point3::new(0.0, 0.0, 0.3);
        let mut short = vec![7u8; 100];
        let err = r.render(&cam, target, &[], &mut short).unwrap_err();
        assert!(matches!(err, Error::Shape { .. }), "{err}");
        let msg = err.to_string();
        assert!(msg.contains("57600") && msg.contains("100"), "{msg}");
        assert!(short.iter().all(|&b| b == 7), "buffer touched on error");

        let mut out = vec![0u8; 160 * 120 * 3];
        for (w, h) in [(0, 120), (160, 0), (MAX_DIMENSION + 1, 1)] {
            let bad = Camera {
                width: w,
                height: h,
                ..cam
            };
            assert_eq!(
                r.render(&bad, target, &[], &mut out),
                Err(invalid_dimensions(w, h))
            );
        }
        for bad in [
            Camera { distance: 0.0, ..cam },
            Camera {
                distance: f32::NAN,
                ..cam
            },
            Camera {
                fov_y_deg: 180.0,
                ..cam
            },
        ] {
            let err = r.render(&bad, target, &[], &mut out).unwrap_err();
            assert!(matches!(err, Error::OutOfRange { .. }), "{err}");
        }
        let err = r
            .render(&cam, Point3::new(f32::NAN, 0.0, 0.0), &[], &mut out)
            .unwrap_err();
        assert!(
            matches!(err, Error::Physics(_)),
            "a diverged trunk is physics: {err}"
        );
        let _: &dyn std::error::Error = &err;
    }

    #[test]
    fn invalid_and_degenerate_primitives_do_not_panic() {
        let cam = small_camera(View::Follow);
        let target = [0.0, 0.0, 0.28];
        let good = cube([0.0, 0.0, 0.28], 0.1, RED);
        let mut nan_pose = good;
        nan_pose.pose.translation = Translation3::new(f32::NAN, 0.0, 0.0);
        let mut nan_rot = good;
        nan_rot.pose.rotation =
            UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f32::NAN, 0.0, 0.0, 0.0));
        let weird = [
            nan_pose,
            nan_rot,
            Primitive {
                shape: Shape::Sphere {
                    radius: f32::INFINITY,
                },
                ..good
            },
            Primitive {
                shape: Shape::Sphere { radius: -1.0 },
                ..good
            },
            Primitive {
                shape: Shape::Sphere { radius: 1e30 },
                ..good
            },
        ];
        let reference = render(&cam, target, &[good]);
        let mut with_bad = vec![good];
        with_bad.extend_from_slice(&weird[..4]);
        assert_eq!(render(&cam, target, &with_bad), reference);
        // Overflowing but finite sizes: anything goes except a panic.
        render(&cam, target, &weird[4..]);

        // Zero-size shapes, including flat boxes, draw nothing or a sliver.
        let zero = [
            Primitive {
                shape: Shape::Box {
                    half_extents: Vector3::zeros(),
                },
                ..good
            },
            Primitive {
                shape: Shape::Box {
                    half_extents: Vector3::new(0.1, 0.1, 0.0),
                },
                ..good
            },
            Primitive {
                shape: Shape::Cylinder {
                    radius: 0.0,
                    half_height: 0.1,
                },
                ..good
            },
            Primitive {
                shape: Shape::Sphere { radius: 0.0 },
                ..good
            },
        ];
        render(&cam, target, &zero);
    }

    #[test]
    fn camera_inside_or_crossing_geometry_is_clipped() {
        // Camera inside a big box: back faces are culled, no panic.
        let cam = small_camera(View::Follow);
        render(&cam, [0.0, 0.0, 0.5], &[cube([0.0, 0.0, 0.5], 5.0, RED)]);

        // A long plank under the camera reaching behind it: without near
        // clipping its far-behind vertices would project mirrored and smear
        // across the sky. The plank must cover the bottom centre of the image
        // and leave the top (sky) alone.
        let cam = Camera {
            distance: 0.5,
            ..small_camera(View::Side)
        };
        let plank = Primitive {
            shape: Shape::Box {
                half_extents: Vector3::new(0.05, 2.0, 0.02),
            },
            pose: Isometry3::translation(0.0, 0.0, 0.25),
            color: RED,
        };
        let img = render(&cam, [0.0, 0.0, 0.3], &[plank]);
        assert!(is_red(pixel(&img, cam.width, 80, 119)), "bottom centre");
        for x in [0, 80, 159] {
            assert!(!is_red(pixel(&img, cam.width, x, 0)), "top row at {x}");
        }
    }

    #[test]
    fn renderer_is_send_and_debug_is_short() {
        fn assert_send<T: Send>() {}
        assert_send::<Renderer>();
        let mut r = Renderer::new();
        let cam = small_camera(View::Top);
        let mut out = vec![0u8; 160 * 120 * 3];
        r.render(&cam, Point3::origin(), &[], &mut out).unwrap();
        assert!(format!("{r:?}").len() < 100);
    }

    #[test]
    fn renderer_reuse_is_deterministic_across_sizes() {
        let mut r = Renderer::new();
        let prims = [cube([0.0, 0.0, 0.1], 0.1, RED)];
        let target = Point3::new(0.0, 0.0, 0.1);
        let small = small_camera(View::Follow);
        let big = Camera::default();
        let mut a = vec![0u8; 160 * 120 * 3];
        let mut b = vec![0u8; 640 * 480 * 3];
        let mut c = vec![0u8; 160 * 120 * 3];
        r.render(&small, target, &prims, &mut a).unwrap();
        r.render(&big, target, &prims, &mut b).unwrap();
        r.render(&small, target, &prims, &mut c).unwrap();
        assert_eq!(a, c);
        r.render(&small, target, &prims, &mut c).unwrap();
        assert_eq!(a, c);
    }
}
