//! The virtual hand of the simulated cell: on-screen pads, and dragging on the part in the 3D
//! view, both become `POST /api/sim/hand` pushes (sent every 100 ms while held, each lasting
//! 250 ms, so letting go ends the push within a quarter second).
//!
//! A drag that starts on the part pushes it: the drag on screen maps onto the camera's right/up
//! axes ([`crate::camera::drag_force`]) and acts at the point under the pointer, so dragging near
//! an edge also twists the part. A drag anywhere else orbits the camera.

use super::app::App;
use super::commands::{input, may_command};
use super::dom;
use super::session::AppRc;
use crate::camera::{drag_force, ray_hits_box};
use nalgebra::Vector3;
use std::cell::RefCell;
use std::rc::Rc;
use web_sys::{Event, PointerEvent, WheelEvent};

/// Newtons per pixel of drag.
const N_PER_PX: f64 = 0.15;
/// Largest drag push, N (twice the paper's Fmax: enough to trip it on purpose).
const MAX_DRAG_N: f64 = 60.0;

fn may_push(app: &App) -> bool {
    app.cell.simulated && may_command(app) && app.cell.holds_lease
}

/// The pad force, N.
fn pad_force() -> f64 {
    input("hand-force")
        .and_then(|i| i.value().parse::<f64>().ok())
        .unwrap_or(20.0)
}

/// One push of the virtual hand, as `POST /api/sim/hand` takes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Force, base frame, N.
    pub force_in_base_n: [f64; 3],
    /// Free torque, base frame, N·m.
    pub torque_in_base_nm: [f64; 3],
    /// Where the force acts, in the outermost load's frame, mm.
    pub point_in_load_mm: [f64; 3],
}

/// The outermost load's frame origin in the tool frame, m: the payload's carrier face (under
/// the fixture) when a payload is mounted, else the fixture's sensor-side face.
fn load_origin_in_tool_m(app: &App) -> Vector3<f64> {
    match (app.scene.part, app.scene.fixture) {
        (Some(_), Some(fixture)) => Vector3::new(0.0, 0.0, 2.0 * fixture.half_extents_m.z),
        _ => Vector3::zeros(),
    }
}

/// A point in the tool frame (m) as a point in the load frame (mm).
fn in_load_mm(app: &App, point_in_tool_m: Vector3<f64>) -> [f64; 3] {
    ((point_in_tool_m - load_origin_in_tool_m(app)) * 1e3).into()
}

/// The outermost load's centre in its own frame, mm (where pad pushes act).
fn load_centre_mm(app: &App) -> [f64; 3] {
    let centre = app
        .scene
        .part
        .or(app.scene.fixture)
        .map(|p| p.tool_from_box.translation.vector)
        .unwrap_or_default();
    in_load_mm(app, centre)
}

/// The twist pads' torque for the pad force `newtons`, N·m: at the same place in the Mmin–Mmax
/// window as the force in the Fmin–Fmax window.
fn twist_nm(app: &App, newtons: f64) -> f64 {
    let th = app.scene.thresholds;
    crate::settings_form::matching_torque_nm(
        newtons,
        (th.fmin_n, th.fmax_n),
        (th.mmin_nm, th.mmax_nm),
    )
}

/// The slider's readout: the pad force and the twist it gives.
pub(super) fn show_pad_force(app: &App) {
    let n = pad_force();
    dom::set_text(
        "hand-force-v",
        &format!("{n:.0} N · {:.1} N·m", twist_nm(app, n)),
    );
}

fn pad_push(app: &App, pad: &str, newtons: f64) -> Option<Push> {
    app.scene.base_from_tool?;
    let point_in_load_mm = load_centre_mm(app);
    let twist = twist_nm(app, newtons);
    let (force, torque) = match pad {
        "+x" => (Vector3::x(), Vector3::zeros()),
        "-x" => (-Vector3::x(), Vector3::zeros()),
        "+y" => (Vector3::y(), Vector3::zeros()),
        "-y" => (-Vector3::y(), Vector3::zeros()),
        "+z" => (Vector3::z(), Vector3::zeros()),
        "-z" => (-Vector3::z(), Vector3::zeros()),
        "+rz" => (Vector3::zeros(), Vector3::z()),
        "-rz" => (Vector3::zeros(), -Vector3::z()),
        _ => return None,
    };
    Some(Push {
        force_in_base_n: (force * newtons).into(),
        torque_in_base_nm: (torque * twist).into(),
        point_in_load_mm,
    })
}

fn set_push(app: &AppRc, push: Option<Push>) {
    let mut a = app.borrow_mut();
    let ending = a.cell.hand.is_some() && push.is_none();
    let starting = a.cell.hand.is_none() && push.is_some();
    a.cell.hand = push;
    a.cell.hand_force_in_base = push
        .map(|p| Vector3::from(p.force_in_base_n))
        .filter(|f| f.norm() > 0.0);
    if starting {
        // Send the first push at the next frame.
        a.cell.hand_sent_ms = f64::NEG_INFINITY;
    }
    if ending {
        drop(a);
        // One last zero push ends the previous one at once.
        let body = featherlift_protocol::motion::VirtualHand {
            force_in_base_n: [0.0; 3],
            torque_in_base_nm: [0.0; 3],
            point_in_load_mm: [0.0; 3],
            duration_ms: 1,
        };
        super::session::run(app, "hand", async move {
            super::api::command(super::api::path::SIM_HAND, &body).await
        });
    }
}

/// Wires the pads, the force slider and the 3D view's pointer.
pub fn wire(app: &AppRc) {
    for pad in dom::all("#hand .pad") {
        let name = pad.dataset().get("push").unwrap_or_default();
        let (a, p) = (app.clone(), pad.clone());
        dom::listen(&pad, "pointerdown", move |e: PointerEvent| {
            e.prevent_default();
            let _ = p.set_pointer_capture(e.pointer_id());
            let push = {
                let app = a.borrow();
                if !may_push(&app) {
                    return;
                }
                pad_push(&app, &name, pad_force())
            };
            dom::set_class(&p, "held", true);
            set_push(&a, push);
        });
        for ev in ["pointerup", "pointercancel", "lostpointercapture"] {
            let (a, p) = (app.clone(), pad.clone());
            dom::listen(&pad, ev, move |_: PointerEvent| {
                dom::set_class(&p, "held", false);
                set_push(&a, None);
            });
        }
    }
    let a = app.clone();
    dom::on("hand-force", "input", move |_: Event| {
        show_pad_force(&a.borrow());
        // A pad held while the slider moves pushes with the new force at once (ease off or
        // press harder without letting go).
        let held = dom::all("#hand .pad.held")
            .into_iter()
            .find_map(|p| p.dataset().get("push"));
        if let Some(name) = held {
            let push = {
                let app = a.borrow();
                if !may_push(&app) {
                    return;
                }
                pad_push(&app, &name, pad_force())
            };
            if push.is_some() {
                let mut app = a.borrow_mut();
                app.cell.hand = push;
                app.cell.hand_force_in_base = push.map(|p| Vector3::from(p.force_in_base_n));
            }
        }
    });
    wire_view(app);
}

/// What a pointer drag on the 3D view is doing.
#[derive(Clone, Copy)]
enum Drag {
    Orbit {
        x: f64,
        y: f64,
    },
    Push {
        x0: f64,
        y0: f64,
        point_in_load_mm: [f64; 3],
    },
}

fn hit_part(app: &App, e: &PointerEvent) -> Option<[f64; 3]> {
    let canvas = dom::by_id("scene")?;
    let (w, h) = (
        f64::from(canvas.client_width()),
        f64::from(canvas.client_height()),
    );
    let ndc_x = 2.0 * f64::from(e.offset_x()) / w - 1.0;
    let ndc_y = 1.0 - 2.0 * f64::from(e.offset_y()) / h;
    let (origin, dir) = app.camera.ray(ndc_x, ndc_y, w / h.max(1.0));
    let tool = app.scene.base_from_tool?;
    let part = app.scene.part?;
    let base_from_box = tool * part.tool_from_box;
    let t = ray_hits_box(origin, dir, &base_from_box, &part.half_extents_m)?;
    let hit_in_tool = tool.inverse_transform_point(&(origin + dir * t));
    Some(in_load_mm(app, hit_in_tool.coords))
}

fn wire_view(app: &AppRc) {
    let Some(canvas) = dom::by_id("scene") else {
        return;
    };
    let drag: Rc<RefCell<Option<Drag>>> = Rc::new(RefCell::new(None));
    let (d, a, c) = (drag.clone(), app.clone(), canvas.clone());
    dom::listen(&canvas, "pointerdown", move |e: PointerEvent| {
        let _ = c.set_pointer_capture(e.pointer_id());
        let (x, y) = (f64::from(e.client_x()), f64::from(e.client_y()));
        let app = a.borrow();
        *d.borrow_mut() = Some(match hit_part(&app, &e).filter(|_| may_push(&app)) {
            Some(point_in_load_mm) => Drag::Push {
                x0: x,
                y0: y,
                point_in_load_mm,
            },
            None => Drag::Orbit { x, y },
        });
    });
    let (d, a) = (drag.clone(), app.clone());
    dom::listen(&canvas, "pointermove", move |e: PointerEvent| {
        let (x, y) = (f64::from(e.client_x()), f64::from(e.client_y()));
        let current = *d.borrow();
        match current {
            Some(Drag::Orbit { x: x0, y: y0 }) => {
                a.borrow_mut().camera.orbit(x - x0, y - y0);
                *d.borrow_mut() = Some(Drag::Orbit { x, y });
            }
            Some(Drag::Push {
                x0,
                y0,
                point_in_load_mm,
            }) => {
                let force = drag_force(&a.borrow().camera, x - x0, y - y0, N_PER_PX, MAX_DRAG_N);
                set_push(
                    &a,
                    Some(Push {
                        force_in_base_n: force.into(),
                        torque_in_base_nm: [0.0; 3],
                        point_in_load_mm,
                    }),
                );
            }
            None => {}
        }
    });
    for ev in ["pointerup", "pointercancel"] {
        let (d, a) = (drag.clone(), app.clone());
        dom::listen(&canvas, ev, move |_: PointerEvent| {
            if matches!(d.borrow_mut().take(), Some(Drag::Push { .. })) {
                set_push(&a, None);
            }
        });
    }
    let a = app.clone();
    dom::listen(&canvas, "wheel", move |e: WheelEvent| {
        e.prevent_default();
        a.borrow_mut().camera.zoom(e.delta_y());
    });
}
