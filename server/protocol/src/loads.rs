//! The loads library: fixtures and payloads with nominal mass, centre of mass and (optionally)
//! rotational inertia and envelope (`/api/loads`), and which of them are mounted (`PUT /api/loads/mounted`).

use serde::{Deserialize, Serialize};

/// Whether a load is the fixture on the sensor or the part held by it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum LoadKind {
    /// The assembly fixture bolted to the sensor.
    Fixture,
    /// The satellite part held by the fixture.
    Payload,
}

/// A library entry as the engineer writes it (`POST /api/loads`, `PUT /api/loads/{id}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// Name, 1..=80 characters, unique.
    pub name: String,
    /// Fixture or payload.
    pub kind: LoadKind,
    /// Nominal mass, kg (0 < m ≤ 300).
    pub mass_kg: f64,
    /// Nominal centre of mass in the tool frame, mm (each |c| ≤ 2000).
    pub com_in_tool_mm: [f64; 3],
    /// Free text (drawing number, notes), ≤ 500 characters.
    #[serde(default)]
    pub description: String,
    /// Rotational inertia about the load's own centre of mass, kg·m², as
    /// `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]` (elements of the symmetric tensor). The load's axes are
    /// taken parallel to the tool axes. Each principal moment ≥ 0, and they satisfy the triangle
    /// inequality. None: not declared (the cell then compensates no rotational inertia for it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_about_com_kg_m2: Option<[f64; 6]>,
    /// Bounding box extent along the tool axes x, y, z, mm (each 0 < e ≤ 5000), for drawing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub envelope_mm: Option<[f64; 3]>,
    /// Centre of that box in the tool frame, mm (each |c| <= 5000). None: the box is taken
    /// centred on the centre of mass. The cell's collision check keeps the box clear of the
    /// cell's obstacles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub envelope_centre_in_tool_mm: Option<[f64; 3]>,
}

/// A library entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Load {
    /// Library id.
    pub id: u32,
    /// The entry.
    #[serde(flatten)]
    pub spec: LoadSpec,
}

/// `GET /api/loads`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LoadList {
    /// Every entry, by id.
    pub loads: Vec<Load>,
    /// What is mounted now.
    pub mounted: MountedLoads,
}

/// `PUT /api/loads/mounted` (operator with lease; refused while moving).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct MountedLoads {
    /// The fixture's library id, if one is mounted.
    pub fixture: Option<u32>,
    /// The payload's library id, if one is mounted.
    pub payload: Option<u32>,
}

/// The schema of [`Load`]: the properties of [`LoadSpec`] plus `id`, in one object (a derived
/// `allOf` would pair `id` with LoadSpec's closed object and admit no entry at all).
#[cfg(feature = "openapi")]
mod load_schema {
    use super::{Load, LoadSpec};
    use utoipa::openapi::schema::{Object, Schema};
    use utoipa::openapi::{RefOr, schema::ObjectBuilder};
    use utoipa::{PartialSchema, ToSchema};

    impl PartialSchema for Load {
        fn schema() -> RefOr<Schema> {
            let mut object = match LoadSpec::schema() {
                RefOr::T(Schema::Object(object)) => object,
                _ => Object::new(),
            };
            object.description = Some("A library entry: its id and the entry.".to_owned());
            let id = ObjectBuilder::new()
                .schema_type(utoipa::openapi::Type::Integer)
                .format(Some(utoipa::openapi::SchemaFormat::KnownFormat(
                    utoipa::openapi::KnownFormat::Int32,
                )))
                .minimum(Some(0))
                .description(Some("Library id."));
            object.properties.insert("id".to_owned(), id.into());
            object.required.insert(0, "id".to_owned());
            RefOr::T(Schema::Object(object))
        }
    }

    impl ToSchema for Load {
        fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
            LoadSpec::schemas(schemas);
        }
    }
}
