//! Settings (read, update with validation, history) and the loads library (list, create,
//! update, mount).
//!
//! Mounting (`PUT /api/loads/mounted`) sends `SetLoads` and then, when a mounted entry declares
//! its rotational inertia, `SetLoadInertia` with fixture + payload combined about their common
//! centre of mass in sensor axes ([`declared_inertia_in_sensor`]), so the cell compensates the
//! inertial torque of turning and braking the part.

use super::error::{ApiError, ApiResult};
use super::extract::{ApiJson, ApiPath, Auth};
use super::session::actor;
use crate::state::AppState;
use crate::store::{audit, records};
use crate::telemetry::frame::{cell_locks, wire_locks};
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use featherlift_cell::control::{CellCommand, DeclaredLoad};
use featherlift_core::Thresholds;
use featherlift_core::inertial::RigidBodyInertia;
use featherlift_protocol::ErrorCode;
use featherlift_protocol::auth::Role;
use featherlift_protocol::loads::{Load, LoadList, LoadSpec, MountedLoads};
use featherlift_protocol::motion::CommandAccepted;
use featherlift_protocol::settings::Settings;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Thresholds (SI) → wire settings (mm, deg).
pub fn wire_settings(t: &Thresholds) -> Settings {
    Settings {
        force_min_n: t.force_min_n,
        force_max_n: t.force_max_n,
        torque_min_nm: t.torque_min_nm,
        torque_max_nm: t.torque_max_nm,
        fit_sigma_factor_k: t.fit_sigma_factor_k,
        fit_min_correlation: t.fit_min_correlation,
        linear_speed_max_mm_per_s: t.linear_speed_max_m_per_s * 1000.0,
        angular_speed_max_deg_per_s: t.angular_speed_max_rad_per_s.to_degrees(),
        filter_cutoff_hz: t.filter_cutoff_hz,
        deadband_hysteresis_n: t.deadband_hysteresis_n,
        deadband_hysteresis_nm: t.deadband_hysteresis_nm,
        deadband_fade_s: t.deadband_fade_s,
        linear_accel_max_mm_per_s2: t.linear_accel_max_m_per_s2 * 1000.0,
        linear_jerk_max_mm_per_s3: t.linear_jerk_max_m_per_s3 * 1000.0,
        angular_accel_max_deg_per_s2: t.angular_accel_max_rad_per_s2.to_degrees(),
        angular_jerk_max_deg_per_s3: t.angular_jerk_max_rad_per_s3.to_degrees(),
        locks: wire_locks(&t.locks),
    }
}

/// Wire settings → thresholds, validated (finite, in range, Fmin < Fmax, Mmin < Mmax, and
/// translation speed ≤ 250 mm/s).
pub fn thresholds_of(s: &Settings) -> ApiResult<Thresholds> {
    if !featherlift_protocol::all_finite(&s.numbers()) {
        return Err(ApiError::invalid("every setting must be a finite number").reason("not_finite"));
    }
    if s.linear_speed_max_mm_per_s > 250.0 {
        return Err(ApiError::invalid(format!(
            "linear_speed_max_mm_per_s is {}, allowed is at most 250 (ISO 10218-1 reduced speed)",
            s.linear_speed_max_mm_per_s
        ))
        .field("linear_speed_max_mm_per_s")
        .reason("above_max")
        .params(featherlift_protocol::Params {
            value: Some(s.linear_speed_max_mm_per_s),
            max: Some(250.0),
            unit: Some("mm/s".into()),
            ..Default::default()
        }));
    }
    let t = Thresholds {
        force_min_n: s.force_min_n,
        force_max_n: s.force_max_n,
        torque_min_nm: s.torque_min_nm,
        torque_max_nm: s.torque_max_nm,
        fit_sigma_factor_k: s.fit_sigma_factor_k,
        fit_min_correlation: s.fit_min_correlation,
        linear_speed_max_m_per_s: s.linear_speed_max_mm_per_s / 1000.0,
        angular_speed_max_rad_per_s: s.angular_speed_max_deg_per_s.to_radians(),
        filter_cutoff_hz: s.filter_cutoff_hz,
        deadband_hysteresis_n: s.deadband_hysteresis_n,
        deadband_hysteresis_nm: s.deadband_hysteresis_nm,
        deadband_fade_s: s.deadband_fade_s,
        linear_accel_max_m_per_s2: s.linear_accel_max_mm_per_s2 / 1000.0,
        linear_jerk_max_m_per_s3: s.linear_jerk_max_mm_per_s3 / 1000.0,
        angular_accel_max_rad_per_s2: s.angular_accel_max_deg_per_s2.to_radians(),
        angular_jerk_max_rad_per_s3: s.angular_jerk_max_deg_per_s3.to_radians(),
        locks: cell_locks(&s.locks),
    };
    t.validate().map_err(settings_refusal)?;
    Ok(t)
}

/// A thresholds refusal as the wire names it: the settings field (mm and degrees, as sent), its
/// value and range.
fn settings_refusal(e: featherlift_core::settings::SettingsError) -> ApiError {
    use featherlift_core::settings::SettingsError as E;
    let (field, reason) = match &e {
        E::NotFinite { field, .. } => (*field, "not_finite"),
        E::OutOfRange { field, .. } => (*field, "out_of_range"),
        E::OutOfRangeOrNegative { field, .. } => (*field, "out_of_range"),
        E::NotLess { lower_field, .. } => (*lower_field, "not_less"),
    };
    let (wire, scale): (String, fn(f64) -> f64) = if let Some(stem) = field.strip_suffix("_m_per_s")
    {
        (format!("{stem}_mm_per_s"), |v| v * 1000.0)
    } else if let Some(stem) = field.strip_suffix("_rad_per_s") {
        (format!("{stem}_deg_per_s"), f64::to_degrees)
    } else {
        (field.to_owned(), |v| v)
    };
    let mut params = super::refusal_params::settings_params(&e);
    for v in [
        &mut params.value,
        &mut params.min,
        &mut params.max,
        &mut params.limit,
    ] {
        *v = v.map(scale);
    }
    let message = match &e {
        E::OutOfRange {
            value, min, max, ..
        } => format!(
            "{wire} is {}, allowed is {} < {wire} <= {}",
            scale(*value),
            scale(*min),
            scale(*max)
        ),
        _ => e.to_string(),
    };
    ApiError::invalid(message)
        .field(wire)
        .reason(reason)
        .params(params)
}

fn check_load(spec: &LoadSpec) -> ApiResult<()> {
    if !(1..=80).contains(&spec.name.chars().count()) || spec.description.chars().count() > 500 {
        return Err(ApiError::invalid(
            "a load needs a name of 1..=80 characters and a description of at most 500",
        ));
    }
    if !(spec.mass_kg.is_finite() && spec.mass_kg > 0.0 && spec.mass_kg <= 300.0) {
        return Err(ApiError::invalid(format!(
            "mass_kg is {}, allowed is 0 < m <= 300",
            spec.mass_kg
        ))
        .field("mass_kg")
        .params(featherlift_protocol::Params::range(
            spec.mass_kg,
            0.0,
            300.0,
            "kg",
        )));
    }
    if !spec
        .com_in_tool_mm
        .iter()
        .all(|c| c.is_finite() && c.abs() <= 2000.0)
    {
        return Err(ApiError::invalid(
            "com_in_tool_mm: each coordinate must be finite with |c| <= 2000 mm",
        ));
    }
    check_envelope_and_inertia(spec)
}

/// Largest principal moment accepted, kg·m² (a 300 kg, 5 m plate has about 625).
const INERTIA_MAX_KG_M2: f64 = 1000.0;

fn check_envelope_and_inertia(spec: &LoadSpec) -> ApiResult<()> {
    if let Some(e) = spec.envelope_mm
        && !e.iter().all(|v| v.is_finite() && *v > 0.0 && *v <= 5000.0)
    {
        return Err(ApiError::invalid(format!(
            "envelope_mm is {e:?}, allowed is each extent finite with 0 < e <= 5000 mm"
        )));
    }
    let Some(i) = spec.inertia_about_com_kg_m2 else {
        return Ok(());
    };
    if !i.iter().all(|v| v.is_finite()) {
        return Err(ApiError::invalid(format!(
            "inertia_about_com_kg_m2 is {i:?}, every element must be finite"
        )));
    }
    let mut p: Vec<f64> = inertia_tensor(&i)
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    p.sort_by(f64::total_cmp);
    let tolerance = 1e-9_f64.max(1e-6 * (p[0].abs() + p[1].abs() + p[2].abs()));
    if p[0] < -tolerance || p[2] > INERTIA_MAX_KG_M2 {
        return Err(ApiError::invalid(format!(
            "inertia_about_com_kg_m2 {i:?} has principal moments {p:?} kg·m², allowed is each \
             0 <= I <= {INERTIA_MAX_KG_M2}"
        )));
    }
    if p[0] + p[1] < p[2] - tolerance {
        return Err(ApiError::invalid(format!(
            "inertia_about_com_kg_m2 {i:?} has principal moments {p:?} kg·m², which violate the \
             triangle inequality (I1 + I2 >= I3 for every rigid body)"
        )));
    }
    Ok(())
}

/// `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]` (tensor elements) → the symmetric 3×3 tensor.
fn inertia_tensor(i: &[f64; 6]) -> Matrix3<f64> {
    let [ixx, iyy, izz, ixy, ixz, iyz] = *i;
    Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz)
}

/// The rotational inertia of `entries` (the mounted fixture and payload) as one rigid body, about
/// their combined centre of mass, in sensor axes, kg·m²; None when no entry declares its inertia
/// (then nothing is declared to the cell).
///
/// Each entry's `inertia_about_com_kg_m2` is taken in the load's own axes, which are assumed
/// parallel to the tool axes (the library has no load orientation); an entry without it counts as
/// a point mass at its `com_in_tool_mm`. The parallel-axis terms come from the entries' nominal
/// masses and `com_in_tool_mm` (a rigid shift of the origin does not change them, so the tool
/// frame's offset from the sensor does not matter); the tensor is then turned into sensor axes
/// with `sensor_from_tool` (the identity in the shipped configurations).
pub fn declared_inertia_in_sensor(
    entries: &[&LoadSpec],
    sensor_from_tool: &UnitQuaternion<f64>,
) -> Option<Matrix3<f64>> {
    if !entries.iter().any(|e| e.inertia_about_com_kg_m2.is_some()) {
        return None;
    }
    let total = entries.iter().fold(RigidBodyInertia::none(), |total, e| {
        total.combined(&RigidBodyInertia {
            mass_kg: e.mass_kg,
            // Tool frame here (see above): only the differences between the centres matter.
            com_in_sensor: Vector3::from(e.com_in_tool_mm) * 1e-3,
            inertia_at_com_in_sensor: e
                .inertia_about_com_kg_m2
                .as_ref()
                .map_or_else(Matrix3::zeros, inertia_tensor),
        })
    });
    let r = sensor_from_tool.to_rotation_matrix();
    Some(r.matrix() * total.inertia_at_com_in_sensor * r.matrix().transpose())
}

/// The rotation of the tool frame in the sensor frame, from `[cell] sensor_from_tool_abc_deg`.
pub fn sensor_from_tool_rotation(config: &crate::config::Config) -> UnitQuaternion<f64> {
    let [a, b, c] = config.cell.sensor_from_tool_abc_deg;
    featherlift_core::frames::rotation_from_abc_deg(a, b, c)
}

/// A 3×3 tensor as rows, rounded to 0.1 g·m², for audit details.
pub fn tensor_rows(i: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| (i[(r, c)] * 1e4).round() / 1e4))
}

/// `GET /api/loads`.
pub async fn list_loads(State(state): State<AppState>, _auth: Auth) -> ApiResult<Json<LoadList>> {
    let loads = state.store.read(records::list_loads).await?;
    let m = state.cell.handle.snapshot().mounted_loads;
    Ok(Json(LoadList {
        loads,
        mounted: MountedLoads {
            fixture: m.fixture,
            payload: m.payload,
        },
    }))
}

/// `POST /api/loads` (engineer).
pub async fn create_load(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(spec): ApiJson<LoadSpec>,
) -> ApiResult<(StatusCode, Json<Load>)> {
    auth.require(&[Role::Engineer], "edit the loads library")?;
    check_load(&spec)?;
    let event = AppState::event(
        &actor(&auth),
        "loads",
        "load_create",
        "ok".into(),
        serde_json::to_string(&spec).unwrap_or_default(),
    );
    let s = spec.clone();
    let id = state
        .store
        .write(move |tx| {
            let id = records::insert_load(tx, &s)?;
            audit::append(tx, &event)?;
            Ok(id)
        })
        .await
        .map_err(|e| match e {
            crate::store::StoreError::Sqlite(_) => ApiError::conflict(
                ErrorCode::Conflict,
                format!("a load named {:?} exists", spec.name),
            ),
            other => other.into(),
        })?;
    Ok((StatusCode::CREATED, Json(Load { id, spec })))
}

/// `PUT /api/loads/{id}` (engineer).
pub async fn update_load(
    State(state): State<AppState>,
    auth: Auth,
    ApiPath(id): ApiPath<u32>,
    ApiJson(spec): ApiJson<LoadSpec>,
) -> ApiResult<Json<Load>> {
    auth.require(&[Role::Engineer], "edit the loads library")?;
    check_load(&spec)?;
    let event = AppState::event(
        &actor(&auth),
        "loads",
        "load_update",
        "ok".into(),
        format!("{{\"id\":{id}}}"),
    );
    let s = spec.clone();
    let found = state
        .store
        .write(move |tx| {
            let found = records::update_load(tx, id, &s)?;
            if found {
                audit::append(tx, &event)?;
            }
            Ok(found)
        })
        .await?;
    if found {
        Ok(Json(Load { id, spec }))
    } else {
        Err(ApiError::not_found(format!("load {id}")))
    }
}

/// `PUT /api/loads/mounted` (holder): which fixture and payload are on the sensor.
pub async fn mount(
    State(state): State<AppState>,
    auth: Auth,
    ApiJson(body): ApiJson<MountedLoads>,
) -> ApiResult<Json<CommandAccepted>> {
    super::control::leased(&state, &auth, "declare the mounted loads")?;
    let loads = state.store.read(records::list_loads).await?;
    for (id, kind) in [
        (body.fixture, featherlift_protocol::loads::LoadKind::Fixture),
        (body.payload, featherlift_protocol::loads::LoadKind::Payload),
    ] {
        if let Some(id) = id
            && !loads.iter().any(|l| l.id == id && l.spec.kind == kind)
        {
            return Err(ApiError::not_found(format!("{kind:?} load {id}")));
        }
    }
    let entries: Vec<&LoadSpec> = loads
        .iter()
        .filter(|l| Some(l.id) == body.fixture || Some(l.id) == body.payload)
        .map(|l| &l.spec)
        .collect();
    let inertia = declared_inertia_in_sensor(&entries, &sensor_from_tool_rotation(&state.config));
    let declared = |id: Option<u32>| {
        let spec = loads.iter().find(|l| Some(l.id) == id)?;
        Some(DeclaredLoad {
            id: spec.id,
            mass_kg: spec.spec.mass_kg,
        })
    };
    let cmd = CellCommand::SetLoads {
        fixture: declared(body.fixture),
        payload: declared(body.payload),
    };
    let mut detail = serde_json::json!({ "fixture": body.fixture, "payload": body.payload });
    if let Some(i) = &inertia {
        detail["inertia_at_com_in_sensor_kg_m2"] = serde_json::json!(tensor_rows(i));
    }
    // The boxes first: a refusal (a box inside an obstacle where the arm stands) changes
    // nothing, not even the declaration.
    let carried = super::collision::carried_shapes(&entries);
    let boxes: Vec<&str> = carried.iter().map(|b| b.name.as_str()).collect();
    state
        .command(
            &actor(&auth),
            "loads_shapes",
            CellCommand::SetCarriedShapes(Box::new(carried)),
            serde_json::json!({ "boxes": boxes }).to_string(),
        )
        .await?;
    let accepted = state
        .command(&actor(&auth), "loads_mount", cmd, detail.to_string())
        .await?;
    let Some(inertia) = inertia else {
        return Ok(Json(accepted));
    };
    let detail = serde_json::json!({ "inertia_at_com_in_sensor_kg_m2": tensor_rows(&inertia) });
    let cmd = CellCommand::SetLoadInertia {
        inertia_at_com_in_sensor: inertia,
    };
    Ok(Json(
        state
            .command(&actor(&auth), "loads_inertia", cmd, detail.to_string())
            .await?,
    ))
}
