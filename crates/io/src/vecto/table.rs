//! VECTO's CSV tables: header with units, comment lines, columns found by name.
//!
//! Every VECTO numeric input (`.vfld`, `.vmap`, `.vtlm`, `.vrlm`, `.vgbs`, `.vtcc`, `.vacc`,
//! `.vcdv`, `.vdri`) is a comma-separated table: one header line, then numbers with `.` as the
//! decimal separator; lines starting with `#` are comments and blank lines are skipped; files
//! written on Windows may begin with a byte-order mark and use a Latin-1 `²`. A header cell is a
//! name and a unit: `n [rpm]`, `engine speed [1/min]`, `<PT1> [s]` or `n in rpm`. Columns are
//! found by name (any of a column's known spellings, case-insensitive); when no header cell is
//! known the columns are taken in their documented order, as VECTO itself does. A unit given in
//! the header must be one the column accepts — a `[rad/s]` where rpm belongs is an error, not
//! a silent factor of 9.55 — and every error names the file, the line and the column.

use crate::error::IoError;

/// One column a reader wants.
#[derive(Debug, Clone, Copy)]
pub struct Col {
    /// The name used in messages (`engine speed`).
    pub name: &'static str,
    /// Known header spellings, lower case, without unit or `<>`.
    pub aliases: &'static [&'static str],
    /// Accepted unit spellings, lower case (empty: any or none).
    pub units: &'static [&'static str],
    /// Whether the file must have it.
    pub required: bool,
}

/// Unit spellings VECTO files use.
pub const RPM: &[&str] = &["rpm", "1/min", "u/min", "min-1", "min^-1"];
pub const NM: &[&str] = &["nm", "n.m", "n m"];
pub const SECONDS: &[&str] = &["s", "sec"];
pub const KMH: &[&str] = &["km/h", "kmh"];
pub const MPS2: &[&str] = &["m/s²", "m/s2", "m/s^2", "m/s\u{fffd}"];
pub const METERS: &[&str] = &["m"];
pub const PERCENT: &[&str] = &["%"];
pub const GRAMS_PER_HOUR: &[&str] = &["g/h"];
pub const NONE: &[&str] = &["-", ""];

/// A parsed table: the wanted columns (`None` where an optional one is absent) and the file
/// line of each row.
#[derive(Debug, Clone, PartialEq)]
pub struct VTable {
    pub columns: Vec<Option<Vec<f64>>>,
    pub lines: Vec<usize>,
}

impl VTable {
    /// A required column (present by construction).
    pub fn col(&self, i: usize) -> &[f64] {
        self.columns[i].as_deref().unwrap_or(&[])
    }
    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.lines.len()
    }
    /// Whether there are no data rows.
    pub fn is_empty(&self) -> bool {
        self.lines.is_empty()
    }
}

/// Text of a VECTO file: UTF-8 if it is, Latin-1 bytes kept as replacement characters
/// otherwise, and without a byte-order mark.
pub fn decode(bytes: &[u8]) -> String {
    let s = String::from_utf8_lossy(bytes);
    s.trim_start_matches('\u{feff}').to_string()
}

/// Splits a header cell into (name, unit), both lower case and trimmed.
pub fn split_header(cell: &str) -> (String, Option<String>) {
    let c = cell.trim().trim_start_matches('\u{feff}');
    let (name, unit) = if let (Some(a), Some(b)) = (c.find('['), c.rfind(']')) {
        if a < b {
            (c[..a].to_string(), Some(c[a + 1..b].to_string()))
        } else {
            (c.to_string(), None)
        }
    } else if let Some((n, u)) = c.split_once(" in ") {
        (n.to_string(), Some(u.to_string()))
    } else {
        (c.to_string(), None)
    };
    // A parenthesis explains the name (`cdx_rel (v_veh)`): not part of it.
    let name = match name.find('(') {
        Some(i) if i > 0 => name[..i].to_string(),
        _ => name,
    };
    let name = name
        .trim()
        .trim_start_matches('<')
        .trim_end_matches('>')
        .trim()
        .to_lowercase();
    (name, unit.map(|u| u.trim().to_lowercase()))
}

/// Reads a table; `source` names the file in errors.
pub fn read(text: &str, source: &str, cols: &[Col]) -> Result<VTable, IoError> {
    let err = |line: usize, m: String| IoError::content(format!("{source}:{line}"), m);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        return Err(IoError::content(
            source,
            format!(
                "the file is empty; expected a header line with {}",
                names(cols)
            ),
        ));
    };
    let cells: Vec<(String, Option<String>)> = header.split(',').map(split_header).collect();
    let by_name: Vec<Option<usize>> = cols
        .iter()
        .map(|c| {
            cells
                .iter()
                .position(|(n, _)| c.aliases.contains(&n.as_str()))
        })
        .collect();
    let positional = by_name.iter().all(Option::is_none);
    let mut index = Vec::with_capacity(cols.len());
    for (k, c) in cols.iter().enumerate() {
        let at = if positional {
            (k < cells.len()).then_some(k)
        } else {
            by_name[k]
        };
        match at {
            None if c.required => {
                return Err(err(
                    hline,
                    format!(
                        "no `{}` column in the header `{header}`; expected columns {}",
                        c.name,
                        names(cols)
                    ),
                ))
            }
            Some(i) => {
                if let Some(u) = &cells[i].1 {
                    if !c.units.is_empty() && !c.units.contains(&u.as_str()) {
                        return Err(err(
                            hline,
                            format!(
                                "column {} `{}` has unit `{u}`; `{}` is read in {} (convert the values and the header)",
                                i + 1,
                                header.split(',').nth(i).unwrap_or("").trim(),
                                c.name,
                                c.units[0]
                            ),
                        ));
                    }
                }
                index.push(Some(i));
            }
            None => index.push(None),
        }
    }
    let mut columns: Vec<Option<Vec<f64>>> = index.iter().map(|i| i.map(|_| vec![])).collect();
    let mut row_lines = Vec::new();
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        for (k, i) in index.iter().enumerate() {
            let Some(i) = *i else { continue };
            let Some(cell) = fields.get(i) else {
                return Err(err(
                    line,
                    format!(
                        "{} values; the `{}` column is number {}",
                        fields.len(),
                        cols[k].name,
                        i + 1
                    ),
                ));
            };
            let x: f64 = cell
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| {
                    err(
                        line,
                        format!("column `{}`: `{cell}` is not a finite number", cols[k].name),
                    )
                })?;
            if let Some(c) = columns[k].as_mut() {
                c.push(x);
            }
        }
        row_lines.push(line);
    }
    if row_lines.is_empty() {
        return Err(IoError::content(
            source,
            "no data rows after the header".to_string(),
        ));
    }
    Ok(VTable {
        columns,
        lines: row_lines,
    })
}

fn names(cols: &[Col]) -> String {
    cols.iter()
        .map(|c| {
            if c.units.is_empty() || c.units == NONE {
                format!("`{}`", c.name)
            } else {
                format!("`{} [{}]`", c.name, c.units[0])
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Checks that `xs` (column `what` of `t`) strictly increases; names the offending line.
pub fn check_increasing(t: &VTable, xs: &[f64], what: &str, source: &str) -> Result<(), IoError> {
    for i in 1..xs.len() {
        if xs[i] <= xs[i - 1] {
            return Err(IoError::content(
                format!("{source}:{}", t.lines[i]),
                format!(
                    "`{what}` must increase from row to row, but {} follows {} (line {})",
                    xs[i],
                    xs[i - 1],
                    t.lines[i - 1]
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const COLS: &[Col] = &[
        Col {
            name: "engine speed",
            aliases: &["n", "engine speed"],
            units: RPM,
            required: true,
        },
        Col {
            name: "torque",
            aliases: &["torque", "m"],
            units: NM,
            required: true,
        },
        Col {
            name: "PT1",
            aliases: &["pt1"],
            units: SECONDS,
            required: false,
        },
    ];

    #[test]
    fn header_spellings_and_comments() {
        let t = read(
            "\u{feff}engine speed [1/min],torque [Nm]\n# note\n\n600,10\n800,20\n",
            "f",
            COLS,
        )
        .unwrap();
        assert_eq!(t.col(0), &[600.0, 800.0]);
        assert_eq!(t.col(1), &[10.0, 20.0]);
        assert!(t.columns[2].is_none());
        assert_eq!(t.lines, vec![4, 5]);
        let t = read("n in rpm,M in Nm,PT1 in s\n600,1,0.5\n", "f", COLS).unwrap();
        assert_eq!(t.col(2), &[0.5]);
        // Unknown names: documented order.
        let t = read("a,b\n1,2\n", "f", COLS).unwrap();
        assert_eq!(t.col(1), &[2.0]);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let e = read("n [rad/s],torque [Nm]\n60,1\n", "x.vfld", COLS)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("x.vfld:1:") && e.contains("rad/s") && e.contains("rpm"),
            "{e}"
        );
        let e = read("n [rpm],torque [Nm]\n600,1\n700,abc\n", "x.vfld", COLS)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("x.vfld:3:") && e.contains("`abc`") && e.contains("torque"),
            "{e}"
        );
        let e = read("n [rpm],pt1 [s]\n600,1\n", "x.vfld", COLS)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no `torque` column"), "{e}");
        let e = read("n [rpm],torque [Nm]\n600\n", "x.vfld", COLS)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("x.vfld:2:"), "{e}");
        assert!(read("", "x", COLS)
            .unwrap_err()
            .to_string()
            .contains("empty"));
    }
}
