//! CAN signals laid out by a DBC file: parsing (the `can-dbc` crate) and the bit packing,
//! identical to `cantools` (checked against a golden file written by cantools,
//! `tests/can/make_golden.py`).
//!
//! # Packing
//! A frame's up to 8 data bytes are one 64-bit word.
//! * Little endian (Intel, `@1`): the word is the bytes read little-endian; the signal is bits
//!   `start … start+size−1` of it.
//! * Big endian (Motorola, `@0`): the DBC start bit names the signal's most significant bit
//!   in the byte-wise "sawtooth" numbering; it is bit `msb = 8·(start div 8) + 7 − start mod 8`
//!   counted from the most significant bit of the word read big-endian, and the signal is
//!   bits `msb … msb+size−1` in that order.
//!
//! # Scaling
//! Physical value `v = factor·raw + offset`. Encoding an integer signal rounds
//! `(v − offset)/factor` half to even (Python's `round`, as cantools does); a value outside
//! the raw range of the field (or not finite) is saturated to it and reported, never wrapped.
//! `SIG_VALTYPE_` float signals carry `(v − offset)/factor` as IEEE 754 single or double.
//!
//! Frames longer than 8 bytes (CAN FD) and multiplexed signals are refused by name.

use can_dbc::{ByteOrder, Dbc, MessageId, MultiplexIndicator, SignalExtendedValueType, ValueType};

/// How a signal's raw bits read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Raw {
    Unsigned,
    Signed,
    Float32,
    Float64,
}

/// One signal's place and scaling in its frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalLayout {
    pub message: String,
    pub name: String,
    pub unit: String,
    /// First bit in the word: `start` (little endian) or `msb` (big endian), see the module doc.
    bit: u32,
    pub size: u32,
    pub big_endian: bool,
    pub raw: Raw,
    pub factor: f64,
    pub offset: f64,
}

/// One message: its identifier and length.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageLayout {
    pub name: String,
    pub id: u32,
    pub extended: bool,
    pub len: u8,
    /// All its signals, in the DBC's order.
    pub signals: Vec<String>,
}

/// A parsed DBC file, checked for what drivelab can pack.
pub struct Database {
    file: String,
    dbc: Dbc,
}

impl SignalLayout {
    fn mask(&self) -> u64 {
        if self.size == 64 {
            u64::MAX
        } else {
            (1u64 << self.size) - 1
        }
    }

    /// Bit shift of the field's least significant bit in the word (read per byte order).
    fn shift(&self) -> u32 {
        if self.big_endian {
            64 - self.bit - self.size
        } else {
            self.bit
        }
    }

    fn word(&self, data: &[u8; 8]) -> u64 {
        if self.big_endian {
            u64::from_be_bytes(*data)
        } else {
            u64::from_le_bytes(*data)
        }
    }

    fn store(&self, data: &mut [u8; 8], w: u64) {
        *data = if self.big_endian {
            w.to_be_bytes()
        } else {
            w.to_le_bytes()
        };
    }

    /// Writes `value` (physical units) into `data`; returns whether it had to be saturated.
    pub fn encode(&self, value: f64, data: &mut [u8; 8]) -> bool {
        let scaled = (value - self.offset) / self.factor;
        let (bits, saturated) = match self.raw {
            Raw::Float32 => ((scaled as f32).to_bits() as u64, !scaled.is_finite()),
            Raw::Float64 => (scaled.to_bits(), !scaled.is_finite()),
            Raw::Unsigned | Raw::Signed => {
                let (lo, hi) = if self.raw == Raw::Signed {
                    let half = 2f64.powi(self.size as i32 - 1);
                    (-half, half - 1.0)
                } else {
                    (0.0, 2f64.powi(self.size as i32) - 1.0)
                };
                let r = scaled.round_ties_even();
                let sat = !(r >= lo && r <= hi);
                let r = if r.is_nan() { 0.0 } else { r.clamp(lo, hi) };
                let bits = if self.raw == Raw::Signed {
                    (r as i64) as u64
                } else {
                    r as u64
                };
                (bits & self.mask(), sat)
            }
        };
        let shift = self.shift();
        let w = self.word(data) & !(self.mask() << shift) | (bits << shift);
        self.store(data, w);
        saturated
    }

    /// The physical value of the signal in `data`.
    pub fn decode(&self, data: &[u8; 8]) -> f64 {
        let bits = (self.word(data) >> self.shift()) & self.mask();
        let raw = match self.raw {
            Raw::Unsigned => bits as f64,
            Raw::Signed => {
                let s = 64 - self.size;
                (((bits << s) as i64) >> s) as f64
            }
            Raw::Float32 => f32::from_bits(bits as u32) as f64,
            Raw::Float64 => f64::from_bits(bits),
        };
        self.factor * raw + self.offset
    }
}

impl Database {
    /// Parses a DBC file's text; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Self, String> {
        let dbc = Dbc::try_from(text).map_err(|e| format!("{file}: not a valid DBC file: {e}"))?;
        Ok(Self {
            file: file.to_string(),
            dbc,
        })
    }

    /// Reads and parses a DBC file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let file = path.display().to_string();
        // Bounded as every input file (a DBC is kilobytes; 64 MiB is far beyond any).
        const LIMIT: u64 = 64 << 20;
        let mut text = String::new();
        use std::io::Read;
        std::fs::File::open(path)
            .and_then(|f| f.take(LIMIT + 1).read_to_string(&mut text))
            .map_err(|e| format!("{file}: cannot read: {e}"))?;
        if text.len() as u64 > LIMIT {
            return Err(format!(
                "{file}: larger than 64 MiB, the limit for a DBC file; expected a CAN database"
            ));
        }
        Self::parse(&file, &text)
    }

    /// The message carrying signal `name` (`Signal` or `Message.Signal`), with the signal's
    /// layout; an unknown or ambiguous name is refused with the names it might mean.
    pub fn signal(&self, name: &str) -> Result<(MessageLayout, SignalLayout), String> {
        let (want_msg, want_sig) = match name.split_once('.') {
            Some((m, s)) => (Some(m), s),
            None => (None, name),
        };
        let hits: Vec<_> = self
            .dbc
            .messages
            .iter()
            .filter(|m| want_msg.is_none_or(|w| w == m.name))
            .flat_map(|m| m.signals.iter().map(move |s| (m, s)))
            .filter(|(_, s)| s.name == want_sig)
            .collect();
        let (m, s) = match hits.as_slice() {
            [one] => *one,
            [] => {
                let mut close: Vec<(usize, String)> = self
                    .dbc
                    .messages
                    .iter()
                    .flat_map(|m| m.signals.iter().map(move |s| (m, s)))
                    .map(|(m, s)| {
                        let full = format!("{}.{}", m.name, s.name);
                        let d = strsim::levenshtein(want_sig, &s.name)
                            .min(strsim::levenshtein(name, &full));
                        (d, full)
                    })
                    .filter(|(d, _)| *d <= 3)
                    .collect();
                close.sort();
                let hint = if close.is_empty() {
                    String::new()
                } else {
                    let names: Vec<_> = close.into_iter().take(3).map(|(_, n)| n).collect();
                    format!("; did you mean {}?", names.join(", "))
                };
                return Err(format!("signal \"{name}\" is not in {}{hint}", self.file));
            }
            many => {
                let names: Vec<_> = many
                    .iter()
                    .map(|(m, s)| format!("{}.{}", m.name, s.name))
                    .collect();
                return Err(format!(
                    "signal \"{name}\" is in several messages of {}: name one of {}",
                    self.file,
                    names.join(", ")
                ));
            }
        };
        let what = format!("{}: {}.{}", self.file, m.name, s.name);
        if m.size > 8 {
            return Err(format!(
                "{what}: message of {} bytes; only classic CAN frames (≤ 8 bytes) are supported",
                m.size
            ));
        }
        if s.multiplexer_indicator != MultiplexIndicator::Plain {
            return Err(format!("{what}: multiplexed signals are not supported"));
        }
        let raw = match self.dbc.extended_value_type_for_signal(m.id, &s.name) {
            Some(SignalExtendedValueType::IEEEfloat32Bit) => Raw::Float32,
            Some(SignalExtendedValueType::IEEEdouble64bit) => Raw::Float64,
            _ if s.value_type == ValueType::Signed => Raw::Signed,
            _ => Raw::Unsigned,
        };
        let size = s.size as u32;
        let want_size = match raw {
            Raw::Float32 => Some(32),
            Raw::Float64 => Some(64),
            _ => None,
        };
        if size == 0 || size > 64 || want_size.is_some_and(|w| w != size) {
            return Err(format!(
                "{what}: {size} bits, expected 1–64 (32 or 64 for a float)"
            ));
        }
        if !(s.factor.is_finite() && s.factor != 0.0 && s.offset.is_finite()) {
            return Err(format!(
                "{what}: factor {} offset {}: expected a finite, non-zero factor",
                s.factor, s.offset
            ));
        }
        let big_endian = s.byte_order == ByteOrder::BigEndian;
        let start = s.start_bit as u32;
        let bit = if big_endian {
            8 * (start / 8) + 7 - start % 8
        } else {
            start
        };
        if start > 63 || bit + size > 8 * m.size as u32 {
            return Err(format!(
                "{what}: start bit {start}, {size} bits: outside the {}-byte frame",
                m.size
            ));
        }
        let (id, extended) = match m.id {
            MessageId::Standard(id) => (id as u32, false),
            MessageId::Extended(id) => (id, true),
        };
        Ok((
            MessageLayout {
                name: m.name.clone(),
                id,
                extended,
                len: m.size as u8,
                signals: m.signals.iter().map(|s| s.name.clone()).collect(),
            },
            SignalLayout {
                message: m.name.clone(),
                name: s.name.clone(),
                unit: s.unit.clone(),
                bit,
                size,
                big_endian,
                raw,
                factor: s.factor,
                offset: s.offset,
            },
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DBC: &str = r#"VERSION ""

BU_: DL CTL

BO_ 256 Meas: 8 DL
 SG_ Speed : 0|16@1+ (0.01,0) [0|655.35] "km/h" CTL
 SG_ Rpm : 23|16@0+ (0.25,0) [0|16383.75] "rpm" CTL
 SG_ Gear : 32|4@1- (1,0) [-8|7] "" CTL

BO_ 512 Cmd: 4 CTL
 SG_ Torque : 7|16@0- (0.1,-100) [-3376.8|3176.7] "N.m" DL
 SG_ Ratio : 16|16@1+ (1,0) [0|0] "" DL

BO_ 2566834176 Ext: 8 CTL
 SG_ F : 0|32@1- (1,0) [0|0] "" DL
 SG_ Speed : 32|8@1+ (1,0) [0|255] "" DL
"#;

    fn db() -> Database {
        Database::parse("bus.dbc", DBC).unwrap()
    }

    #[test]
    fn little_and_big_endian_fields_land_where_cantools_puts_them() {
        let db = db();
        let (_, speed) = db.signal("Meas.Speed").unwrap();
        let (_, rpm) = db.signal("Rpm").unwrap();
        let (_, gear) = db.signal("Gear").unwrap();
        let mut d = [0u8; 8];
        // cantools: Meas.encode({'Speed': 12.34, 'Rpm': 1000.0, 'Gear': -3}).hex()
        // == 'd2040fa00d000000'
        assert!(!speed.encode(12.34, &mut d));
        assert!(!rpm.encode(1000.0, &mut d));
        assert!(!gear.encode(-3.0, &mut d));
        assert_eq!(d, [0xd2, 0x04, 0x0f, 0xa0, 0x0d, 0x00, 0x00, 0x00]);
        assert!((speed.decode(&d) - 12.34).abs() < 1e-9);
        assert_eq!(rpm.decode(&d), 1000.0);
        assert_eq!(gear.decode(&d), -3.0);
    }

    #[test]
    fn out_of_range_values_saturate_and_say_so() {
        let (_, gear) = db().signal("Gear").unwrap();
        let mut d = [0u8; 8];
        assert!(gear.encode(9.0, &mut d));
        assert_eq!(gear.decode(&d), 7.0);
        assert!(gear.encode(f64::NAN, &mut d));
        assert_eq!(gear.decode(&d), 0.0);
        assert!(gear.encode(-20.0, &mut d));
        assert_eq!(gear.decode(&d), -8.0);
    }

    #[test]
    fn names_are_resolved_or_refused_with_their_neighbours() {
        let db = db();
        let e = db.signal("Speed").unwrap_err();
        assert!(e.contains("several") && e.contains("Ext.Speed"), "{e}");
        let e = db.signal("Torq").unwrap_err();
        assert!(e.contains("bus.dbc") && e.contains("Cmd.Torque"), "{e}");
        let (m, _) = db.signal("Ext.F").unwrap();
        assert!(m.extended && m.id == 0x18FE_C800, "{m:?}");
        let e = Database::parse("bad.dbc", "BO_ x").err().unwrap();
        assert!(e.contains("bad.dbc"), "{e}");
    }
}
