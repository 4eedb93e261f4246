//! The three-d (WebGL2) renderer of the live scene.
//!
//! One instanced mesh per unit shape (cylinder, cone, sphere, cube) for opaque shapes, and one
//! translucent sphere mesh for the Fmin sphere and the Fmax shell. Each frame the scene model
//! gives a list of [`Shape`]s; their unit transforms and colours become the instances, so a frame
//! uploads only a few hundred matrices. The canvas keeps its drawing buffer
//! (`preserveDrawingBuffer`) so that screenshots show the frame.

use crate::camera::{FOV_Y_RAD, OrbitCamera};
use crate::shapes::{Shape, ShapeKind};
use three_d::{
    AmbientLight, Camera, ClearState, Context, CpuMaterial, CpuMesh, DirectionalLight, Gm,
    InstancedMesh, Instances, Mat4, PhysicalMaterial, RenderTarget, Srgba, Viewport, degrees, vec3,
};
use wasm_bindgen::{JsCast, JsValue};
use web_sys::{HtmlCanvasElement, WebGl2RenderingContext};

type Batch = Gm<InstancedMesh, PhysicalMaterial>;

/// The GPU side of the scene.
pub struct Renderer {
    context: Context,
    canvas: HtmlCanvasElement,
    opaque: Vec<(ShapeKind, Batch)>,
    translucent_spheres: Batch,
    key_light: DirectionalLight,
    fill_light: DirectionalLight,
    ambient: AmbientLight,
    software: bool,
    /// Drawing-buffer pixels per CSS pixel, relative to the device pixel ratio.
    scale: f64,
}

/// The smallest resolution scale on a GPU.
const MIN_SCALE: f64 = 0.35;
/// The smallest resolution scale on a software rasteriser: there every pixel is upscaled
/// without multisampling, and at 35 % the edges of the arm and the loads are blocks of three
/// screen pixels. A frame at half resolution costs about twice as much, which the frame budget
/// turns into a lower frame rate, never into a busier page (the heartbeats run on a worker).
const SOFTWARE_MIN_SCALE: f64 = 0.5;
/// A frame that costs the page more than this lowers the resolution, ms.
const SLOW_FRAME_MS: f64 = 60.0;
/// A frame cheaper than this raises it again, ms.
const FAST_FRAME_MS: f64 = 15.0;

/// True when WebGL2 runs on a CPU rasteriser (SwiftShader, llvmpipe): a throwaway context is
/// asked for its unmasked renderer name.
fn software_rasteriser() -> bool {
    let probe = || -> Option<String> {
        let canvas: HtmlCanvasElement = super::dom::document()
            .create_element("canvas")
            .ok()?
            .dyn_into()
            .ok()?;
        let gl: WebGl2RenderingContext = canvas.get_context("webgl2").ok()??.dyn_into().ok()?;
        const UNMASKED_RENDERER_WEBGL: u32 = 0x9246;
        let name = gl
            .get_extension("WEBGL_debug_renderer_info")
            .ok()
            .flatten()
            .and_then(|_| gl.get_parameter(UNMASKED_RENDERER_WEBGL).ok())
            .and_then(|v| v.as_string())
            .unwrap_or_default();
        if let Some(lose) = gl.get_extension("WEBGL_lose_context").ok().flatten()
            && let Ok(f) = js_sys::Reflect::get(&lose, &"loseContext".into())
            && let Ok(f) = f.dyn_into::<js_sys::Function>()
        {
            let _ = f.call0(&lose);
        }
        Some(name)
    };
    let name = probe().unwrap_or_default().to_lowercase();
    ["swiftshader", "llvmpipe", "software", "softpipe"]
        .iter()
        .any(|s| name.contains(s))
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer").finish_non_exhaustive()
    }
}

fn unit_mesh(kind: ShapeKind) -> CpuMesh {
    match kind {
        ShapeKind::Cylinder => CpuMesh::cylinder(24),
        ShapeKind::Cone => CpuMesh::cone(24),
        ShapeKind::Sphere => CpuMesh::sphere(20),
        ShapeKind::Cuboid => CpuMesh::cube(),
    }
}

const KINDS: [ShapeKind; 4] = [
    ShapeKind::Cylinder,
    ShapeKind::Cone,
    ShapeKind::Sphere,
    ShapeKind::Cuboid,
];

fn empty_instances() -> Instances {
    Instances {
        transformations: Vec::new(),
        texture_transformations: None,
        colors: Some(Vec::new()),
    }
}

impl Renderer {
    /// Opens a WebGL2 context on `canvas`. On a software rasteriser (SwiftShader: no GPU) the
    /// view is drawn without multisampling and at a reduced, adaptive resolution, so that one
    /// frame costs the page tens of milliseconds instead of a second.
    pub fn new(canvas: HtmlCanvasElement) -> Result<Self, JsValue> {
        let software = software_rasteriser();
        let opts = js_sys::Object::new();
        js_sys::Reflect::set(&opts, &"antialias".into(), &(!software).into())?;
        // No preserveDrawingBuffer: the view is redrawn only when it changes, the page keeps
        // showing the last frame, and screenshots capture the composited page.
        js_sys::Reflect::set(&opts, &"preserveDrawingBuffer".into(), &false.into())?;
        js_sys::Reflect::set(&opts, &"powerPreference".into(), &"high-performance".into())?;
        let gl: WebGl2RenderingContext = canvas
            .get_context_with_context_options("webgl2", &opts)?
            .ok_or_else(|| JsValue::from_str("WebGL2 is not available in this browser"))?
            .dyn_into()?;
        let gl = three_d::context::Context::from_webgl2_context(gl);
        // three-d takes its GL context in an Arc; in the browser there is only one thread.
        #[allow(clippy::arc_with_non_send_sync)]
        let context = Context::from_gl_context(std::sync::Arc::new(gl))
            .map_err(|e| JsValue::from_str(&e.to_string()))?;
        let material = CpuMaterial {
            albedo: Srgba::WHITE,
            roughness: 0.65,
            metallic: 0.05,
            ..Default::default()
        };
        let opaque = KINDS
            .iter()
            .map(|&kind| {
                let mesh = InstancedMesh::new(&context, &empty_instances(), &unit_mesh(kind));
                (
                    kind,
                    Gm::new(mesh, PhysicalMaterial::new_opaque(&context, &material)),
                )
            })
            .collect();
        let translucent_spheres = Gm::new(
            InstancedMesh::new(&context, &empty_instances(), &unit_mesh(ShapeKind::Sphere)),
            PhysicalMaterial::new_transparent(&context, &material),
        );
        let mut renderer = Self {
            key_light: DirectionalLight::new(&context, 2.2, Srgba::WHITE, vec3(-0.4, 0.6, -1.0)),
            fill_light: DirectionalLight::new(&context, 0.9, Srgba::WHITE, vec3(0.6, -0.3, -0.4)),
            ambient: AmbientLight::new(&context, 0.45, Srgba::WHITE),
            context,
            canvas,
            opaque,
            translucent_spheres,
            software,
            scale: 1.0,
        };
        renderer.scale = renderer.max_scale();
        Ok(renderer)
    }

    /// Draws `shapes` seen from `camera`; returns the drawing-buffer size.
    pub fn draw(&mut self, shapes: &[Shape], camera: &OrbitCamera) -> (u32, u32) {
        let (width, height) = self.fit_canvas();
        for (kind, batch) in &mut self.opaque {
            batch.geometry.set_instances(&instances_of(shapes, |s| {
                s.kind() == *kind && !s.color.is_translucent()
            }));
        }
        self.translucent_spheres
            .geometry
            .set_instances(&instances_of(shapes, |s| {
                s.kind() == ShapeKind::Sphere && s.color.is_translucent()
            }));
        let eye = camera.eye();
        let target = camera.target;
        let view = Camera::new_perspective(
            Viewport::new_at_origo(width, height),
            vec3(eye.x as f32, eye.y as f32, eye.z as f32),
            vec3(target.x as f32, target.y as f32, target.z as f32),
            vec3(0.0, 0.0, 1.0),
            degrees(FOV_Y_RAD.to_degrees() as f32),
            0.05,
            60.0,
        );
        let objects = self
            .opaque
            .iter()
            .map(|(_, b)| b)
            .chain(std::iter::once(&self.translucent_spheres))
            .filter(|b| b.geometry.instance_count() > 0);
        RenderTarget::screen(&self.context, width, height)
            .clear(ClearState::color_and_depth(0.93, 0.94, 0.95, 1.0, 1.0))
            .render(
                &view,
                objects,
                &[&self.key_light, &self.fill_light, &self.ambient],
            );
        (width, height)
    }

    /// Compiles every shader program the scene can need, by drawing one invisible (zero-size)
    /// instance of each batch. three-d compiles a program the first time it draws with it, and
    /// the browser then blocks the page's main thread until the compile is done: seconds with
    /// SwiftShader on a loaded machine, enough to starve the lease heartbeat if the compiles
    /// waited for the arm, force arrow and spheres to appear after sign-in. Called once, right
    /// after the first frame, while the sign-in form is up.
    pub fn warm_up(&mut self) {
        let invisible = Instances {
            transformations: vec![Mat4::new(
                0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            )],
            texture_transformations: None,
            colors: Some(vec![Srgba::new(0, 0, 0, 0)]),
        };
        for (_, batch) in &mut self.opaque {
            batch.geometry.set_instances(&invisible);
        }
        self.translucent_spheres.geometry.set_instances(&invisible);
        let (width, height) = (self.canvas.width().max(1), self.canvas.height().max(1));
        let view = Camera::new_perspective(
            Viewport::new_at_origo(width, height),
            vec3(3.0, 3.0, 2.0),
            vec3(0.0, 0.0, 0.0),
            vec3(0.0, 0.0, 1.0),
            degrees(FOV_Y_RAD.to_degrees() as f32),
            0.05,
            60.0,
        );
        let objects = self
            .opaque
            .iter()
            .map(|(_, b)| b)
            .chain(std::iter::once(&self.translucent_spheres));
        RenderTarget::screen(&self.context, width, height).render(
            &view,
            objects,
            &[&self.key_light, &self.fill_light, &self.ambient],
        );
        // Wait for the compiles here, not in a later frame.
        let _: Vec<[u8; 4]> = RenderTarget::screen(&self.context, 1, 1).read_color();
    }

    /// Counts pixels that differ from the background, by reading the frame back (tests and the
    /// first-frame check only: it stalls the GPU).
    pub fn drawn_pixels(&self) -> usize {
        let (width, height) = (self.canvas.width(), self.canvas.height());
        let pixels: Vec<[u8; 4]> = RenderTarget::screen(&self.context, width, height).read_color();
        pixels
            .iter()
            .filter(|p| {
                (i32::from(p[0]) - 237).abs()
                    + (i32::from(p[1]) - 240).abs()
                    + (i32::from(p[2]) - 242).abs()
                    > 24
            })
            .count()
    }

    /// Follows the frame budget: lowers the resolution when a frame costs the page more than
    /// [`SLOW_FRAME_MS`], raises it again when frames are cheap.
    /// The cap is [`crate::pacing::max_resolution_scale`] for the canvas's size now.
    pub fn adapt(&mut self, frame_cost_ms: f64) {
        let max = self.max_scale();
        let min = if self.software {
            SOFTWARE_MIN_SCALE
        } else {
            MIN_SCALE
        }
        .min(max);
        if frame_cost_ms > SLOW_FRAME_MS {
            self.scale = (self.scale * 0.8).max(min);
        } else if frame_cost_ms < FAST_FRAME_MS {
            self.scale = (self.scale * 1.05).min(max);
        }
    }

    /// "software 60 %" or "GPU 100 %": how the view is drawn, for the frame line.
    pub fn describe(&self) -> String {
        format!(
            "{} {:.0} %",
            if self.software { "software" } else { "GPU" },
            self.scale * 100.0
        )
    }

    fn device_pixel_ratio() -> f64 {
        web_sys::window()
            .map(|w| w.device_pixel_ratio())
            .filter(|r| r.is_finite() && *r > 0.0)
            .unwrap_or(1.0)
    }

    /// The largest scale for the canvas's size now (a small view at full resolution).
    fn max_scale(&self) -> f64 {
        crate::pacing::max_resolution_scale(
            self.software,
            f64::from(self.canvas.client_width()),
            f64::from(self.canvas.client_height()),
            Self::device_pixel_ratio(),
        )
    }

    /// Makes the drawing buffer match the canvas's CSS size times the device pixel ratio and
    /// the resolution scale (capped for the size now: a grown view is not drawn at a scale
    /// meant for a small one until the next adaptation).
    fn fit_canvas(&mut self) -> (u32, u32) {
        self.scale = self.scale.min(self.max_scale());
        let ratio = Self::device_pixel_ratio() * self.scale;
        let width = ((f64::from(self.canvas.client_width()) * ratio) as u32).max(1);
        let height = ((f64::from(self.canvas.client_height()) * ratio) as u32).max(1);
        if self.canvas.width() != width || self.canvas.height() != height {
            self.canvas.set_width(width);
            self.canvas.set_height(height);
        }
        (width, height)
    }
}

fn instances_of(shapes: &[Shape], keep: impl Fn(&Shape) -> bool) -> Instances {
    let mut transformations = Vec::new();
    let mut colors = Vec::new();
    for shape in shapes.iter().filter(|s| keep(s)) {
        let Some(m) = shape.unit_transform() else {
            continue;
        };
        let m = m.cast::<f32>();
        transformations.push(Mat4::new(
            m[(0, 0)],
            m[(1, 0)],
            m[(2, 0)],
            m[(3, 0)],
            m[(0, 1)],
            m[(1, 1)],
            m[(2, 1)],
            m[(3, 1)],
            m[(0, 2)],
            m[(1, 2)],
            m[(2, 2)],
            m[(3, 2)],
            m[(0, 3)],
            m[(1, 3)],
            m[(2, 3)],
            m[(3, 3)],
        ));
        let c = shape.color;
        colors.push(Srgba::new(c.0, c.1, c.2, c.3));
    }
    Instances {
        transformations,
        texture_transformations: None,
        colors: Some(colors),
    }
}
