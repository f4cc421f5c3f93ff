//! The signal registry and the main bus (seed 004's "main bus", seed 003's naming).
//!
//! Every signal is named `Component_Description_Unit`, e.g. `Engine_Speed_radps`,
//! `Clutch_SlipSpeed_radps`, `Gearbox_Gear_1`. `Component` and `Description` are
//! CamelCase words; `Unit` comes from the closed list [`UnitToken`]. Measurements and commands
//! are separate components (`Engine_*` is written by the engine, `EngineCmd_*` by its
//! controller).
//!
//! **One writer per signal:** registration takes the writer's name and refuses a second writer.
//! Names are resolved to a [`SignalId`] once, when a vehicle is assembled; the per-step path
//! reads and writes plain `f64` slots by index — no string lookups, no allocation.
//!
//! **Overrides** (HIL, fault injection) live in the bus, not in components: an overridden
//! signal returns the override's value (a constant, a time table linear in time, or the
//! writer's value scaled and offset — a sensor's gain or offset error) to every reader. The writer's own internal state is untouched, so the
//! override models a sensor or command-line fault, exactly as seed 004 describes.

use std::collections::BTreeMap;

use crate::error::CoreError;
use crate::table::Table1D;

/// The closed list of unit tokens a signal name may end in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitToken {
    Radps,
    Rpm,
    Rad,
    Nm,
    N,
    M,
    Mps,
    Kmh,
    Mps2,
    Kg,
    Kgps,
    Gps,
    W,
    KW,
    J,
    KWh,
    K,
    DegC,
    S,
    Pct,
    One,
    Bool,
    V,
    A,
    Ah,
    Kgm2,
}

impl UnitToken {
    /// All tokens, as written in signal names.
    pub const ALL: [(&'static str, UnitToken, &'static str); 26] = [
        ("radps", UnitToken::Radps, "rad/s"),
        ("rpm", UnitToken::Rpm, "1/min"),
        ("rad", UnitToken::Rad, "rad"),
        ("Nm", UnitToken::Nm, "N·m"),
        ("N", UnitToken::N, "N"),
        ("m", UnitToken::M, "m"),
        ("mps", UnitToken::Mps, "m/s"),
        ("kmh", UnitToken::Kmh, "km/h"),
        ("mps2", UnitToken::Mps2, "m/s²"),
        ("kg", UnitToken::Kg, "kg"),
        ("kgps", UnitToken::Kgps, "kg/s"),
        ("gps", UnitToken::Gps, "g/s"),
        ("W", UnitToken::W, "W"),
        ("kW", UnitToken::KW, "kW"),
        ("J", UnitToken::J, "J"),
        ("kWh", UnitToken::KWh, "kWh"),
        ("K", UnitToken::K, "K"),
        ("degC", UnitToken::DegC, "°C"),
        ("s", UnitToken::S, "s"),
        ("pct", UnitToken::Pct, "%"),
        (
            "1",
            UnitToken::One,
            "dimensionless (counts, indices, ratios)",
        ),
        ("bool", UnitToken::Bool, "0 or 1"),
        ("V", UnitToken::V, "V"),
        ("A", UnitToken::A, "A"),
        ("Ah", UnitToken::Ah, "A·h"),
        ("kgm2", UnitToken::Kgm2, "kg·m²"),
    ];

    /// Parses a token as written in a signal name.
    pub fn parse(s: &str) -> Option<UnitToken> {
        Self::ALL
            .iter()
            .find(|(t, _, _)| *t == s)
            .map(|(_, u, _)| *u)
    }

    /// The token as written in signal names.
    pub fn token(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, u, _)| *u == self)
            .map(|(t, _, _)| *t)
            .unwrap_or("?")
    }

    /// The unit in human-readable form.
    pub fn symbol(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, u, _)| *u == self)
            .map(|(_, _, s)| *s)
            .unwrap_or("?")
    }
}

fn is_camel_word(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_uppercase())
        && chars.all(|c| c.is_ascii_alphanumeric())
}

/// Checks a signal name and returns its unit token.
pub fn parse_signal_name(name: &str) -> Result<UnitToken, CoreError> {
    let err = |problem: String| CoreError::SignalName {
        name: name.into(),
        problem,
    };
    let parts: Vec<&str> = name.split('_').collect();
    if parts.len() != 3 {
        return Err(err(format!(
            "has {} part(s) separated by `_`; expected exactly three: Component_Description_Unit",
            parts.len()
        )));
    }
    if !is_camel_word(parts[0]) {
        return Err(err(format!(
            "component `{}` must be a CamelCase word (letters and digits, starting upper-case)",
            parts[0]
        )));
    }
    if !is_camel_word(parts[1]) {
        return Err(err(format!(
            "description `{}` must be a CamelCase word (letters and digits, starting upper-case)",
            parts[1]
        )));
    }
    UnitToken::parse(parts[2]).ok_or_else(|| {
        let list: Vec<&str> = UnitToken::ALL.iter().map(|(t, _, _)| *t).collect();
        err(format!(
            "unit `{}` is not one of the unit tokens: {}",
            parts[2],
            list.join(", ")
        ))
    })
}

/// Index of a registered signal: a plain slot number into the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SignalId(pub u16);

/// What the registry knows about one signal.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalSpec {
    pub name: String,
    pub unit: UnitToken,
    /// The one component allowed to write it.
    pub writer: String,
    /// One line of help for `drivelab list signals`.
    pub doc: String,
}

/// All signals of an assembled vehicle, by name and by id, and which of them are energy
/// meters (with their role in the energy audit).
#[derive(Debug, Clone, Default)]
pub struct Registry {
    specs: Vec<SignalSpec>,
    by_name: BTreeMap<String, SignalId>,
    meters: Vec<crate::component::MeterSpec>,
}

impl Registry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }

    /// Registers a signal written by `writer`; fails on a malformed name or a second writer.
    pub fn register(&mut self, name: &str, writer: &str, doc: &str) -> Result<SignalId, CoreError> {
        let unit = parse_signal_name(name)?;
        if let Some(id) = self.by_name.get(name) {
            return Err(CoreError::DuplicateWriter {
                name: name.into(),
                existing: self.specs[id.0 as usize].writer.clone(),
                new: writer.into(),
            });
        }
        let id = SignalId(
            u16::try_from(self.specs.len()).map_err(|_| CoreError::SignalName {
                name: name.into(),
                problem: "too many signals (at most 65535)".into(),
            })?,
        );
        self.specs.push(SignalSpec {
            name: name.into(),
            unit,
            writer: writer.into(),
            doc: doc.into(),
        });
        self.by_name.insert(name.into(), id);
        Ok(id)
    }

    /// The id of a signal that may be absent (at set-up time, never per step).
    pub fn find(&self, name: &str) -> Option<SignalId> {
        self.by_name.get(name).copied()
    }

    /// Resolves a name (at set-up time, never per step); the error suggests close names.
    pub fn lookup(&self, name: &str) -> Result<SignalId, CoreError> {
        self.by_name.get(name).copied().ok_or_else(|| {
            let lower = name.to_ascii_lowercase();
            let close: Vec<&str> = self
                .by_name
                .keys()
                .filter(|k| {
                    let kl = k.to_ascii_lowercase();
                    let stem = |s: &str| {
                        s.rsplit_once('_')
                            .map(|(a, _)| a.to_string())
                            .unwrap_or_default()
                    };
                    kl.contains(&lower)
                        || lower.contains(&kl)
                        || stem(&kl) == stem(&lower)
                        || strsim::levenshtein(&kl, &lower) <= 2
                })
                .map(|s| s.as_str())
                .take(5)
                .collect();
            let hint = if close.is_empty() {
                "; `drivelab list signals` lists them all".to_string()
            } else {
                format!("; did you mean {}?", close.join(", "))
            };
            CoreError::UnknownSignal {
                name: name.into(),
                hint,
            }
        })
    }

    /// Tags signal `id` (a cumulative energy, J) as an energy meter.
    pub fn tag_meter(
        &mut self,
        id: SignalId,
        role: crate::component::Role,
        key: &str,
        group: &str,
    ) -> Result<(), CoreError> {
        let spec = &self.specs[id.0 as usize];
        if spec.unit != UnitToken::J {
            return Err(CoreError::SignalName {
                name: spec.name.clone(),
                problem: "an energy meter must be in J".into(),
            });
        }
        if self.meters.iter().any(|m| m.key == key) {
            return Err(CoreError::SignalName {
                name: spec.name.clone(),
                problem: format!("a second meter with the audit key `{key}`"),
            });
        }
        self.meters.push(crate::component::MeterSpec {
            signal: spec.name.clone(),
            role,
            key: key.into(),
            group: group.into(),
        });
        Ok(())
    }

    /// The energy meters, in registration order.
    pub fn meters(&self) -> &[crate::component::MeterSpec] {
        &self.meters
    }

    /// The spec of a signal.
    pub fn spec(&self, id: SignalId) -> &SignalSpec {
        &self.specs[id.0 as usize]
    }

    /// All signals in registration order.
    pub fn specs(&self) -> &[SignalSpec] {
        &self.specs
    }

    /// Number of signals.
    pub fn len(&self) -> usize {
        self.specs.len()
    }

    /// True when nothing is registered.
    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }
}

/// What an override holds a signal at.
#[derive(Debug, Clone, PartialEq)]
pub enum Override {
    /// A constant value.
    Constant(f64),
    /// A value over simulation time (linear between points, held at the ends).
    TimeTable(Table1D),
    /// The writer's value, scaled and offset: `scale·v + offset` (a sensor fault).
    Affine { scale: f64, offset: f64 },
}

impl Override {
    /// What readers see when the writer wrote `v` at time `t`.
    #[inline]
    fn apply(&self, v: f64, t: f64) -> f64 {
        match self {
            Override::Constant(c) => *c,
            Override::TimeTable(tab) => tab.eval(t),
            Override::Affine { scale, offset } => scale * v + offset,
        }
    }
}

/// The main bus: one `f64` slot per registered signal, plus the overrides.
#[derive(Debug, Clone)]
pub struct Bus {
    values: Vec<f64>,
    overrides: Vec<Option<Override>>,
    any_override: bool,
    time: f64,
}

impl Bus {
    /// A bus with a zeroed slot for every signal of `registry`.
    pub fn new(registry: &Registry) -> Self {
        Self {
            values: vec![0.0; registry.len()],
            overrides: vec![None; registry.len()],
            any_override: false,
            time: 0.0,
        }
    }

    /// Sets the simulation time used to evaluate time-table overrides.
    #[inline]
    pub fn set_time(&mut self, t: f64) {
        self.time = t;
    }

    /// Writes a signal (the writer's value, unless the signal is overridden).
    #[inline(always)]
    pub fn set(&mut self, id: SignalId, v: f64) {
        let i = id.0 as usize;
        self.values[i] = if self.any_override {
            match &self.overrides[i] {
                Some(o) => o.apply(v, self.time),
                None => v,
            }
        } else {
            v
        };
    }

    /// Writes the contiguous slots `start..start + values.len()` at once (a component's whole
    /// measurement block), applying any overrides among them.
    #[inline]
    pub fn set_block(&mut self, start: SignalId, values: &[f64]) {
        let s = start.0 as usize;
        let e = s + values.len();
        self.values[s..e].copy_from_slice(values);
        if self.any_override {
            for i in s..e {
                if let Some(o) = &self.overrides[i] {
                    self.values[i] = o.apply(self.values[i], self.time);
                }
            }
        }
    }

    /// Writes a slot without looking at its override: for a writer that applies the overrides
    /// of its whole range afterwards ([`Bus::apply_overrides`]).
    #[inline(always)]
    pub fn set_raw(&mut self, id: SignalId, v: f64) {
        self.values[id.0 as usize] = v;
    }

    /// The slots `start..start + len` for a writer that fills its whole block in place; it
    /// must call [`Bus::apply_overrides`] on the same range when done.
    #[inline]
    pub fn block_mut(&mut self, start: SignalId, len: usize) -> &mut [f64] {
        let s = start.0 as usize;
        &mut self.values[s..s + len]
    }

    /// Applies the overrides among the slots `start..start + len`, once, after their writer
    /// filled them in place.
    #[inline]
    pub fn apply_overrides(&mut self, start: SignalId, len: usize) {
        if self.any_override {
            let s = start.0 as usize;
            for i in s..s + len {
                if let Some(o) = &self.overrides[i] {
                    self.values[i] = o.apply(self.values[i], self.time);
                }
            }
        }
    }

    /// Reads a signal as every reader sees it.
    #[inline(always)]
    pub fn get(&self, id: SignalId) -> f64 {
        self.values[id.0 as usize]
    }

    /// Holds a signal at an override from now on; the slot takes the value at once.
    pub fn set_override(&mut self, id: SignalId, o: Override) {
        let i = id.0 as usize;
        self.values[i] = o.apply(self.values[i], self.time);
        self.overrides[i] = Some(o);
        self.any_override = true;
    }

    /// Releases an override; the next write by the signal's writer takes effect.
    pub fn clear_override(&mut self, id: SignalId) {
        self.overrides[id.0 as usize] = None;
        self.any_override = self.overrides.iter().any(Option::is_some);
    }

    /// Whether any signal is overridden.
    pub fn has_overrides(&self) -> bool {
        self.any_override
    }

    /// Whether signal `id` is overridden.
    pub fn is_overridden(&self, id: SignalId) -> bool {
        self.overrides[id.0 as usize].is_some()
    }

    /// All current values, in registry order.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::table::Extrapolation;

    #[test]
    fn names_follow_component_description_unit() {
        assert_eq!(
            parse_signal_name("Engine_Speed_radps").unwrap(),
            UnitToken::Radps
        );
        assert_eq!(parse_signal_name("Gearbox_Gear_1").unwrap(), UnitToken::One);
        for bad in [
            "Engine_Speed",
            "engine_Speed_radps",
            "Engine_Speed_furlong",
            "Engine_Sp-eed_rpm",
            "A_B_C_rpm",
        ] {
            let e = parse_signal_name(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
        let e = parse_signal_name("Engine_Speed_furlong")
            .unwrap_err()
            .to_string();
        assert!(e.contains("radps") && e.contains("furlong"), "{e}");
    }

    #[test]
    fn one_writer_per_signal() {
        let mut r = Registry::new();
        r.register("Engine_Speed_radps", "engine", "").unwrap();
        let e = r.register("Engine_Speed_radps", "driver", "").unwrap_err();
        assert!(matches!(e, CoreError::DuplicateWriter { .. }));
        assert!(e.to_string().contains("engine") && e.to_string().contains("driver"));
    }

    #[test]
    fn lookup_suggests_close_names() {
        let mut r = Registry::new();
        r.register("Engine_Speed_radps", "engine", "").unwrap();
        let e = r.lookup("Engine_Speed_rpm").unwrap_err().to_string();
        assert!(e.contains("Engine_Speed_radps"), "{e}");
    }

    #[test]
    fn overrides_replace_what_readers_see() {
        let mut r = Registry::new();
        let a = r.register("Engine_Speed_radps", "engine", "").unwrap();
        let b = r.register("Vehicle_Speed_mps", "chassis", "").unwrap();
        let mut bus = Bus::new(&r);
        bus.set(a, 10.0);
        assert_eq!(bus.get(a), 10.0);
        bus.set_override(a, Override::Constant(99.0));
        bus.set(a, 11.0);
        assert_eq!(bus.get(a), 99.0);
        let tab = Table1D::new("o", vec![0.0, 10.0], vec![0.0, 5.0], Extrapolation::Clamp).unwrap();
        bus.set_override(b, Override::TimeTable(tab));
        bus.set_time(4.0);
        bus.set(b, 123.0);
        assert_eq!(bus.get(b), 2.0);
        bus.clear_override(a);
        bus.set(a, 12.0);
        assert_eq!(bus.get(a), 12.0);
        bus.set_block(a, &[1.0, 7.0]);
        assert_eq!(
            (bus.get(a), bus.get(b)),
            (1.0, 2.0),
            "a block write keeps b's override"
        );
    }

    #[test]
    fn an_affine_override_scales_and_offsets_each_write_once() {
        let mut r = Registry::new();
        let a = r.register("Battery_Soc_pct", "battery", "").unwrap();
        let b = r.register("Vehicle_Speed_mps", "chassis", "").unwrap();
        let mut bus = Bus::new(&r);
        bus.set_override(
            a,
            Override::Affine {
                scale: 2.0,
                offset: 1.0,
            },
        );
        bus.set(a, 10.0);
        assert_eq!(bus.get(a), 21.0);
        bus.set(a, 10.0);
        assert_eq!(
            bus.get(a),
            21.0,
            "applied to the writer's value, not compounded"
        );
        // In place: the writer fills its block, then the overrides apply once.
        let blk = bus.block_mut(a, 2);
        blk[0] = 3.0;
        blk[1] = 4.0;
        bus.apply_overrides(a, 2);
        assert_eq!((bus.get(a), bus.get(b)), (7.0, 4.0));
        bus.set_block(a, &[5.0, 6.0]);
        assert_eq!((bus.get(a), bus.get(b)), (11.0, 6.0));
    }
}
