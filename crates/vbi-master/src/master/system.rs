//! Systems of FMU components and connections (serde JSON), and loading a system into initialized
//! FMU instances for the [`Master`]. Nothing here knows what the components are.
//!
//! ```json
//! { "components": [
//!     {"name": "bridge",  "fmu": "Bridge.fmu",  "parameters": {"n_modes": 3}},
//!     {"name": "vehicle", "fmu": "Vehicle.fmu", "parameters": {"v": 16.67}} ],
//!   "connections": [
//!     {"from": "vehicle.contact.F",  "to": "bridge.contact.F"},
//!     {"from": "vehicle.contact.x",  "to": "bridge.contact.x"},
//!     {"from": "vehicle.contact.vx", "to": "bridge.contact.vx"},
//!     {"from": "bridge.contact.w",   "to": "vehicle.contact.w"},
//!     {"from": "bridge.contact.v",   "to": "vehicle.contact.v"} ],
//!   "order": ["vehicle", "bridge"],
//!   "record": [{"column": "w_mid", "variable": "bridge.midspan.w"}],
//!   "restart_times": [0.675] }
//! ```
//! Relative FMU paths are relative to the system file. `order` (optional) is the Gauss–Seidel
//! stepping order and the evaluation order of the exchange; `restart_times` (optional) are times
//! where inputs are not smooth (see [`super`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Link, Master, MasterOptions};
use crate::importer::{Fmu, Instance, InstanceOptions};
use vbi_core::Grid;
use vbi_core::{Error, Result};

/// One FMU component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComponentSpec {
    /// Instance name (no dots).
    pub name: String,
    /// Path of the .fmu file.
    pub fmu: PathBuf,
    /// Parameter values set in initialization mode (Real, or Integer when the variable is).
    #[serde(default)]
    pub parameters: BTreeMap<String, f64>,
    /// Parameter values set only if the FMU has a variable of that name (for third-party FMUs).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub optional_parameters: BTreeMap<String, f64>,
}

/// A connection `comp.var` → `comp.var`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConnectionSpec {
    pub from: String,
    pub to: String,
}

/// A recorded output column.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    pub column: String,
    /// `comp.var`.
    pub variable: String,
}

/// A system's connections, order and records by component index.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    pub links: Vec<Link>,
    pub order: Vec<usize>,
    pub records: Vec<(usize, String)>,
}

/// A co-simulation system.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    pub components: Vec<ComponentSpec>,
    pub connections: Vec<ConnectionSpec>,
    #[serde(default)]
    pub order: Vec<String>,
    #[serde(default)]
    pub record: Vec<RecordSpec>,
    #[serde(default)]
    pub restart_times: Vec<f64>,
    /// Exchange passes per communication point (default 2).
    #[serde(default)]
    pub sweeps: Option<usize>,
}

impl SystemSpec {
    /// Reads a system file; relative FMU paths become relative to its folder.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::File {
            path: path.into(),
            reason: format!("cannot read: {e}"),
        })?;
        let mut s: SystemSpec = serde_json::from_str(&text).map_err(|e| Error::File {
            path: path.into(),
            reason: format!("malformed system: {e}"),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        for c in &mut s.components {
            if c.fmu.is_relative() {
                c.fmu = base.join(&c.fmu);
            }
        }
        Ok(s)
    }

    fn index(&self, name: &str) -> Option<usize> {
        self.components.iter().position(|c| c.name == name)
    }

    /// Splits `comp.var` into (component index, variable).
    fn port(&self, s: &str, what: &str) -> Result<(usize, String)> {
        let (c, v) = s.split_once('.').ok_or_else(|| {
            Error::param(what, format!("`{s}` is not of the form component.variable"))
        })?;
        let i = self
            .index(c)
            .ok_or_else(|| Error::param(what, format!("`{s}`: unknown component `{c}`")))?;
        Ok((i, v.to_string()))
    }

    /// Validates names and resolves connections, order and records to indices.
    pub fn resolve(&self) -> Result<Resolved> {
        if self.components.is_empty() {
            return Err(Error::param("components", "the system has no components"));
        }
        for (i, c) in self.components.iter().enumerate() {
            if c.name.is_empty() || c.name.contains('.') {
                return Err(Error::param(
                    "components",
                    format!(
                        "component name `{}` must be non-empty and without dots",
                        c.name
                    ),
                ));
            }
            if self.index(&c.name) != Some(i) {
                return Err(Error::param(
                    "components",
                    format!("component name `{}` appears twice", c.name),
                ));
            }
        }
        if self.connections.is_empty() && self.components.len() > 1 {
            return Err(Error::param(
                "connections",
                format!(
                    "the system has {} components but no connections: they would run uncoupled",
                    self.components.len()
                ),
            ));
        }
        let mut links: Vec<Link> = Vec::with_capacity(self.connections.len());
        for c in &self.connections {
            let what = format!("connection {} -> {}", c.from, c.to);
            let link = Link {
                from: self.port(&c.from, &what)?,
                to: self.port(&c.to, &what)?,
            };
            if links.iter().any(|l| l.to == link.to) {
                return Err(Error::param(
                    what,
                    format!("the input `{}` is already connected", c.to),
                ));
            }
            links.push(link);
        }
        self.check_records_and_restarts()?;
        let order = self
            .order
            .iter()
            .map(|n| {
                self.index(n)
                    .ok_or_else(|| Error::param("order", format!("unknown component `{n}`")))
            })
            .collect::<Result<Vec<_>>>()?;
        let records = self
            .record
            .iter()
            .map(|r| self.port(&r.variable, &format!("record {}", r.column)))
            .collect::<Result<Vec<_>>>()?;
        Ok(Resolved {
            links,
            order,
            records,
        })
    }

    /// Record columns are distinct (and not `t`); restart times are finite and > 0.
    fn check_records_and_restarts(&self) -> Result<()> {
        for (i, r) in self.record.iter().enumerate() {
            if r.column.is_empty() || r.column == "t" {
                return Err(Error::param(
                    "record",
                    format!("column name `{}` is empty or the time column", r.column),
                ));
            }
            if self.record[..i].iter().any(|q| q.column == r.column) {
                return Err(Error::param(
                    "record",
                    format!("column `{}` appears twice", r.column),
                ));
            }
        }
        if let Some(t) = self
            .restart_times
            .iter()
            .find(|t| !(t.is_finite() && **t > 0.0))
        {
            return Err(Error::param(
                "restart_times",
                format!("must be finite times > 0, got {t}"),
            ));
        }
        if self.sweeps == Some(0) {
            return Err(Error::param("sweeps", "must be at least 1, got 0"));
        }
        Ok(())
    }

    /// Opens, instantiates and initializes every component at t0 (stop time `t_end`).
    pub fn instantiate(
        &self,
        t0: f64,
        t_end: f64,
        opts: &InstanceOptions,
    ) -> Result<Vec<Instance>> {
        let mut out = Vec::with_capacity(self.components.len());
        // Components of the same FMU share one unpacked copy and one loaded binary (a train of
        // 50 MovingForce instances opens MovingForce.fmu once).
        let mut opened: Vec<(&Path, Fmu)> = Vec::new();
        for c in &self.components {
            let ctx = |e: Error| match e {
                Error::Fmi(m) => Error::Fmi(format!("component `{}`: {m}", c.name)),
                Error::InvalidParameter { field, reason } => {
                    Error::param(format!("{}.{field}", c.name), reason)
                }
                other => Error::Msg(format!("component `{}`: {other}", c.name)),
            };
            let fmu = match opened.iter().find(|(p, _)| *p == c.fmu.as_path()) {
                Some((_, f)) => f.clone(),
                None => {
                    let f = Fmu::open(&c.fmu).map_err(ctx)?;
                    opened.push((c.fmu.as_path(), f.clone()));
                    f
                }
            };
            let mut inst = fmu.instantiate(&c.name, opts).map_err(ctx)?;
            inst.setup_experiment(None, t0, Some(t_end)).map_err(ctx)?;
            inst.enter_initialization_mode().map_err(ctx)?;
            for (k, v) in &c.parameters {
                inst.set_number_by_name(k, *v).map_err(ctx)?;
            }
            for (k, v) in &c.optional_parameters {
                if inst.description().variable(k).is_some() {
                    inst.set_number_by_name(k, *v).map_err(ctx)?;
                }
            }
            inst.exit_initialization_mode().map_err(ctx)?;
            out.push(inst);
        }
        Ok(out)
    }

    /// Loads the system and builds a master over `grid` (restart times and order from the system,
    /// algorithm and extrapolation from `opts`).
    pub fn master(&self, grid: Grid, opts: &MasterOptions) -> Result<Master<Instance>> {
        let Resolved {
            links,
            order,
            records,
        } = self.resolve()?;
        let slaves = self.instantiate(grid.t0, grid.t_end(), &InstanceOptions::default())?;
        let mut o = opts.clone();
        if o.order.is_empty() {
            o.order = order;
        }
        if o.restart_times.is_empty() {
            o.restart_times = self.restart_times.clone();
        }
        if let Some(s) = self.sweeps {
            o.sweeps = s;
        }
        Master::new(slaves, &links, &records, grid, o)
    }

    /// Column names of the recorded outputs.
    pub fn columns(&self) -> Vec<String> {
        self.record.iter().map(|r| r.column.clone()).collect()
    }
}
