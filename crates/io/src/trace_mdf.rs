//! A run's trace as an ASAM MDF 4.1 file, for the measurement tools calibration engineers
//! already use (asammdf, CANape, MDA).
//!
//! # Layout
//! - One data group with one channel group, `drivelab run`; its master channel is `time_s`
//!   (s), then one channel per recorded signal, in the trace's order.
//! - A channel is a 64-bit little-endian float, or a 32-bit signed integer where the signal is
//!   dimensionless or boolean and every sample is a whole number (gears, modes, states,
//!   flags), so a tool shows a gear as a gear.
//! - Each channel carries its unit (`##TX` at the channel's unit link) and its description
//!   (`##TX` at its comment link), as the signal registry gives them.
//! - The file's comment (`##MD`, `<HDcomment>`) says what made it and holds the run's
//!   properties (run id, vehicle, scenario, and every setting) as `<common_properties>`.
//!
//! # Key decisions
//! The blocks are written by the `mf4-rs` crate's writer. Its high-level API sets names but
//! not units, channel comments or the file's metadata, so those three are written as
//! `##TX`/`##MD` blocks through its block API and linked at the offsets MDF 4.1 fixes (channel:
//! unit link at 72, comment at 80; header: comment at 64). The `##MD` block's bytes (24-byte
//! header, no links, zero-terminated XML padded to 8 bytes) are composed here, as the crate
//! has no writer for it. The file is written under a temporary name and renamed.

use std::path::Path;

use drivelab_core::trace::Trace;
use mf4_rs::blocks::common::DataType;
use mf4_rs::blocks::text_block::TextBlock;
use mf4_rs::writer::{ColumnData, MdfWriter};

use crate::error::IoError;

use crate::trace_info::whole;
pub use crate::trace_info::ChannelInfo;

/// Offsets of links inside blocks, fixed by MDF 4.1.
const CN_UNIT_LINK: u64 = 72;
const CN_COMMENT_LINK: u64 = 80;
const HD_COMMENT_LINK: u64 = 64;

/// Escapes text for XML.
fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// An `##MD` block holding `text` (XML).
fn metadata_block(text: &str) -> Vec<u8> {
    let mut body = text.as_bytes().to_vec();
    body.push(0);
    while !body.len().is_multiple_of(8) {
        body.push(0);
    }
    let mut out = Vec::with_capacity(24 + body.len());
    out.extend_from_slice(b"##MD");
    out.extend_from_slice(&[0; 4]);
    out.extend_from_slice(&((24 + body.len()) as u64).to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// The file's `<HDcomment>`: what made it, and `properties` as named values.
fn header_comment(properties: &[(String, String)]) -> String {
    let mut s = String::from("<HDcomment xmlns=\"http://www.asam.net/mdf/v4\"><TX>drivelab run trace</TX><tool_id>drivelab</tool_id><common_properties>");
    for (k, v) in properties {
        s.push_str(&format!("<e name=\"{}\">{}</e>", xml(k), xml(v)));
    }
    s.push_str("</common_properties></HDcomment>");
    s
}

fn mdf_err(path: &Path, e: impl std::fmt::Display) -> IoError {
    IoError::content(path.display().to_string(), format!("writing MDF4: {e}"))
}

/// Writes `trace` to `path` as MDF 4.1; `info` is one entry per signal (the trace's order),
/// `properties` the run's metadata.
pub fn write_mdf4(
    path: &Path,
    trace: &Trace,
    info: &[ChannelInfo],
    properties: &[(String, String)],
) -> Result<(), IoError> {
    if info.len() != trace.names.len() {
        return Err(IoError::content(
            path.display().to_string(),
            format!(
                "{} channel descriptions for {} signals",
                info.len(),
                trace.names.len()
            ),
        ));
    }
    let tmp = path.with_extension("mf4.tmp");
    let tmp_str = tmp
        .to_str()
        .ok_or_else(|| mdf_err(path, "the path is not valid UTF-8"))?;
    let result = write_to(tmp_str, path, trace, info, properties);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| IoError::Fs {
        path: path.to_path_buf(),
        source: e,
    })
}

fn write_to(
    tmp: &str,
    path: &Path,
    trace: &Trace,
    info: &[ChannelInfo],
    properties: &[(String, String)],
) -> Result<(), IoError> {
    let e = |x: mf4_rs::error::MdfError| mdf_err(path, x);
    let mut w = MdfWriter::new(tmp).map_err(e)?;
    w.init_mdf_file().map_err(e)?;
    let md = metadata_block(&header_comment(properties));
    w.write_block_with_id(&md, "md_hd_comment").map_err(e)?;
    w.update_block_link("hd_block", HD_COMMENT_LINK, "md_hd_comment")
        .map_err(e)?;
    let cg = w.add_channel_group(None, |_| {}).map_err(e)?;
    w.set_channel_group_comment(&cg, "drivelab run")
        .map_err(e)?;
    let time = w
        .add_channel(&cg, None, |ch| {
            ch.data_type = DataType::FloatLE;
            ch.bit_count = 64;
            ch.name = Some("time_s".into());
        })
        .map_err(e)?;
    w.set_time_channel(&time).map_err(e)?;
    let label = |w: &mut MdfWriter, cn: &str, unit: &str, comment: &str| {
        for (text, offset, kind) in [
            (unit, CN_UNIT_LINK, "unit"),
            (comment, CN_COMMENT_LINK, "comment"),
        ] {
            if text.is_empty() {
                continue;
            }
            let id = format!("tx_{kind}_{cn}");
            let bytes = TextBlock::new(text).to_bytes().map_err(e)?;
            w.write_block_with_id(&bytes, &id).map_err(e)?;
            w.update_block_link(cn, offset, &id).map_err(e)?;
        }
        Ok::<(), IoError>(())
    };
    label(&mut w, &time, "s", "simulation time")?;
    let integer: Vec<bool> = trace
        .columns
        .iter()
        .zip(info)
        .map(|(c, i)| i.countable && whole(c))
        .collect();
    let mut prev = time.clone();
    for ((name, i), &int) in trace.names.iter().zip(info).zip(&integer) {
        let cn = w
            .add_channel(&cg, Some(&prev), |ch| {
                if int {
                    ch.data_type = DataType::SignedIntegerLE;
                    ch.bit_count = 32;
                } else {
                    ch.data_type = DataType::FloatLE;
                    ch.bit_count = 64;
                }
                ch.name = Some(name.clone());
            })
            .map_err(e)?;
        label(&mut w, &cn, &i.unit, &i.comment)?;
        prev = cn;
    }
    let ints: Vec<Vec<i64>> = trace
        .columns
        .iter()
        .zip(&integer)
        .map(|(c, &int)| {
            if int {
                c.iter().map(|&v| v as i64).collect()
            } else {
                Vec::new()
            }
        })
        .collect();
    let mut columns = vec![ColumnData::F64(&trace.time)];
    for ((c, &int), iv) in trace.columns.iter().zip(&integer).zip(&ints) {
        columns.push(if int {
            ColumnData::I64(iv)
        } else {
            ColumnData::F64(c)
        });
    }
    w.start_data_block_for_cg(&cg, 0).map_err(e)?;
    w.write_columns(&cg, &columns).map_err(e)?;
    w.finish_data_block(&cg).map_err(e)?;
    w.finalize().map_err(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_block_is_aligned_and_sized() {
        let b = metadata_block("<HDcomment/>");
        assert_eq!(&b[..4], b"##MD");
        assert_eq!(b.len() % 8, 0);
        assert_eq!(
            u64::from_le_bytes(b[8..16].try_into().unwrap()) as usize,
            b.len()
        );
        assert_eq!(&b[24..36], b"<HDcomment/>");
        assert_eq!(b[36], 0);
    }

    #[test]
    fn properties_are_escaped() {
        let s = header_comment(&[("set".into(), "a<b & \"c\"".into())]);
        assert!(s.contains("<e name=\"set\">a&lt;b &amp; &quot;c&quot;</e>"));
    }

    #[test]
    fn a_trace_round_trips_through_the_crates_reader() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mf4");
        let trace = Trace {
            time: vec![0.0, 0.1, 0.2],
            names: vec!["Speed_kmh".into(), "Gear_1".into()],
            columns: vec![vec![1.5, 2.25, 3.125], vec![1.0, 2.0, 2.0]],
        };
        let info = vec![
            ChannelInfo {
                unit: "km/h".into(),
                comment: "speed".into(),
                countable: false,
            },
            ChannelInfo {
                unit: String::new(),
                comment: "gear".into(),
                countable: true,
            },
        ];
        write_mdf4(&path, &trace, &info, &[("vehicle".into(), "bus".into())]).unwrap();
        assert!(!path.with_extension("mf4.tmp").exists());
        let mdf = mf4_rs::api::mdf::MDF::from_file(path.to_str().unwrap()).unwrap();
        let groups = mdf.channel_groups();
        assert_eq!(groups.len(), 1);
        let chans = groups[0].channels();
        let names: Vec<String> = chans
            .iter()
            .map(|c| c.name().unwrap().unwrap_or_default())
            .collect();
        assert_eq!(names, ["time_s", "Speed_kmh", "Gear_1"]);
        let speed: Vec<f64> = chans[1]
            .values()
            .unwrap()
            .into_iter()
            .map(|v| match v {
                Some(mf4_rs::parsing::decoder::DecodedValue::Float(x)) => x,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(speed, trace.columns[0]);
    }
}
