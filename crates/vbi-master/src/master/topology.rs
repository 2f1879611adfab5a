//! Topology: the options, stepping order and connections of a system, validated once, as ports.
//!
//! A component's *ports* are its connected inputs (input slots, each fed by one connection) and
//! its exchanged outputs (output slots, each the source of one or more connections). Everything
//! here is decided in [`Topology::new`] and read-only afterwards.

use super::{Algorithm, CoSimSlave, Link, MasterOptions};
use crate::importer::Causality;
use vbi_core::{Error, Result};

/// The exchanged ports of one component.
#[derive(Clone, Debug, Default)]
pub(super) struct Port {
    /// Exchanged outputs (output slots).
    pub out_vrs: Vec<u32>,
    /// Connected inputs (input slots).
    pub in_vrs: Vec<u32>,
    /// The connection feeding each input slot.
    pub in_conn: Vec<usize>,
    /// Gauss–Seidel: a component stepping later interpolates from one of these outputs.
    pub feeds_later: bool,
    /// Gauss–Seidel: some input is interpolated (its source steps earlier).
    pub has_interp: bool,
}

/// A connection from an output slot to an input slot.
#[derive(Clone, Copy, Debug)]
pub(super) struct Conn {
    pub src: usize,
    pub src_slot: usize,
    /// The destination component.
    pub dst: usize,
    /// Gauss–Seidel: the source steps before the destination, so the destination's input is
    /// interpolated through the source's new value.
    pub interp: bool,
}

/// A recorded output: exchanged (an output slot) or read only for the recording.
#[derive(Clone, Copy, Debug)]
pub(super) enum Recorded {
    Exchanged { comp: usize, slot: usize },
    Other { comp: usize, vr: u32 },
}

/// The validated system.
#[derive(Clone, Debug)]
pub(super) struct Topology {
    pub ports: Vec<Port>,
    pub conns: Vec<Conn>,
    /// Gauss–Seidel stepping order and evaluation order of the exchange.
    pub order: Vec<usize>,
    /// `source.var -> destination.var` of each connection (for messages).
    pub names: Vec<String>,
}

impl Topology {
    /// Checks the options and resolves `links` against the slaves' variables.
    pub fn new<S: CoSimSlave>(slaves: &[S], links: &[Link], opts: &MasterOptions) -> Result<Self> {
        check_options(opts)?;
        let order = stepping_order(slaves.len(), &opts.order)?;
        let mut pos = vec![0; slaves.len()];
        for (i, &c) in order.iter().enumerate() {
            pos[c] = i;
        }
        let mut topo = Topology {
            ports: vec![Port::default(); slaves.len()],
            conns: Vec::with_capacity(links.len()),
            order,
            names: Vec::with_capacity(links.len()),
        };
        let gs = opts.algorithm == Algorithm::GaussSeidel;
        for l in links {
            topo.connect(slaves, l, |s, d| gs && pos[s] < pos[d])?;
        }
        for cn in topo.conns.clone() {
            topo.ports[cn.src].feeds_later |= cn.interp;
        }
        for port in topo.ports.iter_mut() {
            port.has_interp = port.in_conn.iter().any(|&ci| topo.conns[ci].interp);
        }
        if opts.extrapolation > 0 {
            topo.check_interpolation(slaves)?;
        }
        Ok(topo)
    }

    /// Adds the connection `l` (validated: an output to an unconnected input of another component).
    fn connect<S: CoSimSlave>(
        &mut self,
        slaves: &[S],
        l: &Link,
        interp: impl Fn(usize, usize) -> bool,
    ) -> Result<()> {
        let ((s, sv), (d, dv)) = ((l.from.0, &l.from.1), (l.to.0, &l.to.1));
        let name = |i: usize, end: &str| {
            slaves
                .get(i)
                .map(|s| s.name().to_string())
                .ok_or_else(|| Error::param("connection", format!("unknown {end} component")))
        };
        let (sname, dname) = (name(s, "source")?, name(d, "target")?);
        let what = format!("connection {sname}.{sv} -> {dname}.{dv}");
        let var = |i: usize, v: &str| {
            slaves[i]
                .real_variable(v)
                .map_err(|e| Error::Fmi(format!("{what}: {}", strip(&e))))
        };
        let ((svr, scaus), (dvr, dcaus)) = (var(s, sv)?, var(d, dv)?);
        let refuse = |why: String| Err(Error::Fmi(format!("{what}: {why}")));
        if scaus != Causality::Output {
            return refuse(format!(
                "`{sname}.{sv}` is not an output (causality {scaus:?})"
            ));
        }
        if dcaus != Causality::Input {
            return refuse(format!(
                "`{dname}.{dv}` is not an input (causality {dcaus:?})"
            ));
        }
        if s == d {
            return refuse("a component cannot feed itself".into());
        }
        if self.ports[d].in_vrs.contains(&dvr) {
            return refuse(format!("input `{dname}.{dv}` is already connected"));
        }
        let src_slot = slot_of(&mut self.ports[s].out_vrs, svr);
        self.ports[d].in_vrs.push(dvr);
        self.ports[d].in_conn.push(self.conns.len());
        self.names.push(format!("{sname}.{sv} -> {dname}.{dv}"));
        self.conns.push(Conn {
            src: s,
            src_slot,
            dst: d,
            interp: interp(s, d),
        });
        Ok(())
    }

    /// Every component with inputs must accept input derivatives (extrapolation order > 0).
    fn check_interpolation<S: CoSimSlave>(&self, slaves: &[S]) -> Result<()> {
        for (c, port) in self.ports.iter().enumerate() {
            if !port.in_vrs.is_empty() && !slaves[c].can_interpolate_inputs() {
                return Err(Error::Fmi(format!(
                    "component `{}` cannot interpolate inputs (canInterpolateInputs=\"false\"): \
                     use extrapolation order 0",
                    slaves[c].name()
                )));
            }
        }
        Ok(())
    }

    /// Resolves the recorded outputs (component index, variable name).
    pub fn recorded<S: CoSimSlave>(
        &self,
        slaves: &[S],
        records: &[(usize, String)],
    ) -> Result<Vec<Recorded>> {
        records
            .iter()
            .map(|(c, var)| {
                let s = slaves
                    .get(*c)
                    .ok_or_else(|| Error::param("record", "unknown component"))?;
                let (vr, _) = s.real_variable(var).map_err(|e| {
                    Error::Fmi(format!("recording `{}.{var}`: {}", s.name(), strip(&e)))
                })?;
                Ok(match self.ports[*c].out_vrs.iter().position(|&v| v == vr) {
                    Some(slot) => Recorded::Exchanged { comp: *c, slot },
                    None => Recorded::Other { comp: *c, vr },
                })
            })
            .collect()
    }
}

fn check_options(opts: &MasterOptions) -> Result<()> {
    if opts.extrapolation > 2 {
        return Err(Error::param(
            "extrapolation",
            format!("must be 0, 1 or 2, got {}", opts.extrapolation),
        ));
    }
    if opts.sweeps == 0 {
        return Err(Error::param("sweeps", "must be at least 1"));
    }
    Ok(())
}

/// `order` checked to be a permutation of the `n` components (empty: as given).
fn stepping_order(n: usize, order: &[usize]) -> Result<Vec<usize>> {
    if order.is_empty() {
        return Ok((0..n).collect());
    }
    let mut seen = vec![false; n];
    for &c in order {
        if c >= n || std::mem::replace(&mut seen[c], true) {
            return Err(Error::param(
                "order",
                "must list every component exactly once",
            ));
        }
    }
    if order.len() != n {
        return Err(Error::param(
            "order",
            "must list every component exactly once",
        ));
    }
    Ok(order.to_vec())
}

/// The slot of `vr` in `vrs`, appended if new.
fn slot_of(vrs: &mut Vec<u32>, vr: u32) -> usize {
    match vrs.iter().position(|&v| v == vr) {
        Some(i) => i,
        None => {
            vrs.push(vr);
            vrs.len() - 1
        }
    }
}

/// The message of an FMI error without its `FMI: ` prefix (for messages that add context).
pub(super) fn strip(e: &Error) -> String {
    match e {
        Error::Fmi(m) => m.clone(),
        other => other.to_string(),
    }
}
