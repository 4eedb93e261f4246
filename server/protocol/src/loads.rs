//! The loads library: fixtures and payloads with nominal mass and centre of mass
//! (`/api/loads`), and which of them are mounted (`PUT /api/loads/mounted`).

use serde::{Deserialize, Serialize};

/// Whether a load is the fixture on the sensor or the part held by it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadKind {
    /// The assembly fixture bolted to the sensor.
    Fixture,
    /// The satellite part held by the fixture.
    Payload,
}

/// A library entry as the engineer writes it (`POST /api/loads`, `PUT /api/loads/{id}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
pub struct LoadList {
    /// Every entry, by id.
    pub loads: Vec<Load>,
    /// What is mounted now.
    pub mounted: MountedLoads,
}

/// `PUT /api/loads/mounted` (operator with lease; refused while moving).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MountedLoads {
    /// The fixture's library id, if one is mounted.
    pub fixture: Option<u32>,
    /// The payload's library id, if one is mounted.
    pub payload: Option<u32>,
}
