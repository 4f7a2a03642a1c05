//! OpenCV calibration files (`cv::FileStorage`, as `calibrateCamera`'s
//! sample writes `out_camera_data.yml`), YAML or JSON, read for the four
//! entries a rig needs: `camera_matrix`, `distortion_coefficients`,
//! `image_width`, `image_height`. Every other entry is skipped.
//!
//! The YAML subset is parsed by hand, because OpenCV's output is not
//! standard YAML (`%YAML:1.0`, the `!!opencv-matrix` tag, reals such as
//! `1.`): top-level `key: value` lines, a matrix as the indented map
//! `rows`, `cols`, `dt`, `data: [ … ]` whose data may span lines, `#`
//! comments. JSON goes through serde_json after the one repair OpenCV's
//! older writers need (`1.` → `1.0`). Errors name the line (YAML) or the
//! entry.

use std::collections::BTreeMap;

use anyhow::{Result, anyhow, bail};

/// What a rig takes from a calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// `k1, k2, p1, p2, k3`.
    pub dist: [f64; 5],
}

/// One entry's value, as far as the rig needs it.
#[derive(Debug, Clone, PartialEq)]
enum Node {
    Scalar(String),
    /// An `!!opencv-matrix`'s fields as written (`rows`, `cols`, `dt`,
    /// `data` and their lines), decoded only when the rig needs it, so an
    /// entry the rig ignores (a two-channel `image_points`, say) cannot
    /// fail the file.
    YamlMatrix(BTreeMap<String, (usize, String)>),
    JsonMatrix(serde_json::Map<String, serde_json::Value>),
    /// A sequence or map the rig does not need.
    Other,
}

/// An entry and where it is: `line N` (YAML) or the key (JSON).
type Entries = BTreeMap<String, (Node, String)>;

/// Parses a calibration file's text (YAML or JSON, told by its first
/// character).
pub fn parse(text: &str) -> Result<Calibration> {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    let entries = if t.starts_with('{') {
        parse_json(text)?
    } else if t.starts_with("%YAML") {
        parse_yaml(text)?
    } else {
        bail!("line 1: neither OpenCV YAML (a %YAML:1.0 header) nor JSON (an object)");
    };
    calibration(&entries)
}

/// Cuts a `#` comment that is not inside a quoted string.
fn strip_comment(line: &str) -> &str {
    let mut quoted = false;
    for (i, c) in line.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '#' if !quoted => return &line[..i],
            _ => {}
        }
    }
    line
}

/// `key: rest` when the line starts with a plain key.
fn key_value(line: &str) -> Option<(&str, &str)> {
    let (k, rest) = line.split_once(':')?;
    let k = k.trim();
    let plain = !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    plain.then(|| (k, rest.trim()))
}

/// A top-level YAML entry being read: its key and line, the rest of its
/// line, and its indented lines.
struct Pending {
    key: String,
    line: usize,
    rest: String,
    children: Vec<(usize, String)>,
}

fn parse_yaml(text: &str) -> Result<Entries> {
    let mut entries = Entries::new();
    let mut current: Option<Pending> = None;
    let mut header = false;
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        if !header {
            if raw.trim().is_empty() {
                continue;
            }
            if !raw.trim_start_matches('\u{feff}').starts_with("%YAML") {
                bail!("line {line_no}: expected the %YAML:1.0 header");
            }
            header = true;
            continue;
        }
        let line = strip_comment(raw).trim_end();
        if line.trim().is_empty() || line == "---" || line == "..." {
            continue;
        }
        if line.starts_with([' ', '\t', '-']) {
            match current.as_mut() {
                Some(c) => c.children.push((line_no, line.trim().to_string())),
                None => bail!("line {line_no}: an indented line before any entry"),
            }
            continue;
        }
        let Some((key, rest)) = key_value(line) else {
            bail!("line {line_no}: expected `name: value`, found {line:?}");
        };
        if let Some(c) = current.take() {
            finish_yaml_entry(&mut entries, c)?;
        }
        current = Some(Pending {
            key: key.to_string(),
            line: line_no,
            rest: rest.to_string(),
            children: Vec::new(),
        });
    }
    if !header {
        bail!("line 1: expected the %YAML:1.0 header (the file is empty)");
    }
    if let Some(c) = current.take() {
        finish_yaml_entry(&mut entries, c)?;
    }
    Ok(entries)
}

fn finish_yaml_entry(entries: &mut Entries, p: Pending) -> Result<()> {
    let Pending {
        key,
        line,
        rest,
        children,
    } = p;
    let node = if rest.starts_with("!!opencv-matrix") {
        Node::YamlMatrix(yaml_matrix_fields(&children)?)
    } else if rest.is_empty() || rest.starts_with(['[', '{', '!']) || !children.is_empty() {
        Node::Other
    } else {
        Node::Scalar(rest.trim_matches('"').to_string())
    };
    if entries
        .insert(key.clone(), (node, format!("line {line}")))
        .is_some()
    {
        bail!("line {line}: {key} is given twice");
    }
    Ok(())
}

/// The indented map of an `!!opencv-matrix`: `rows`, `cols`, `dt`, and
/// `data: [ … ]` continued over as many lines as it takes.
fn yaml_matrix_fields(children: &[(usize, String)]) -> Result<BTreeMap<String, (usize, String)>> {
    let mut fields: BTreeMap<String, (usize, String)> = BTreeMap::new();
    let mut last: Option<String> = None;
    for (n, child) in children {
        match key_value(child) {
            Some((k, v)) => {
                fields.insert(k.to_string(), (*n, v.to_string()));
                last = Some(k.to_string());
            }
            None => match last.as_ref().and_then(|k| fields.get_mut(k)) {
                Some((_, v)) => {
                    v.push(' ');
                    v.push_str(child);
                }
                None => bail!("line {n}: expected `rows`, `cols`, `dt` or `data`"),
            },
        }
    }
    Ok(fields)
}

/// A matrix's `(rows, cols, data)`, decoded from its YAML fields.
fn yaml_matrix(line: &str, fields: &BTreeMap<String, (usize, String)>) -> Result<Matrix> {
    let get = |k: &str| {
        fields
            .get(k)
            .ok_or_else(|| anyhow!("{line}: the matrix has no {k}"))
    };
    let int = |k: &str| -> Result<usize> {
        let (n, v) = get(k)?;
        v.parse()
            .map_err(|_| anyhow!("line {n}: {k} = {v:?} is not a count"))
    };
    let (rows, cols) = (int("rows")?, int("cols")?);
    let (dn, dt) = get("dt")?;
    check_dt(dt.trim_matches('"')).map_err(|e| anyhow!("line {dn}: {e}"))?;
    let (n, data) = get("data")?;
    let inner = data
        .strip_prefix('[')
        .and_then(|d| d.trim_end().strip_suffix(']'))
        .ok_or_else(|| anyhow!("line {n}: data must be a list `[ … ]` (is its `]` missing?)"))?;
    let values = inner
        .split(',')
        .map(|s| {
            let s = s.trim();
            s.parse::<f64>()
                .map_err(|_| anyhow!("line {n}: data holds {s:?}, not a number"))
        })
        .collect::<Result<Vec<f64>>>()?;
    if Some(values.len()) != rows.checked_mul(cols) {
        bail!(
            "line {n}: data holds {} values but rows × cols = {rows} × {cols}",
            values.len()
        );
    }
    Ok((rows, cols, values))
}

/// A decoded matrix: rows, columns, row-major data.
type Matrix = (usize, usize, Vec<f64>);

/// One channel of a numeric type (`d`, `f`, `i`, …, or `1d`).
fn check_dt(dt: &str) -> Result<()> {
    let ty = dt.trim_start_matches('1');
    if ty.len() == 1 && "ucwsifd".contains(ty) {
        Ok(())
    } else {
        Err(anyhow!(
            "dt = {dt:?}: a one-channel numeric matrix is needed (d, f, i, …)"
        ))
    }
}

/// OpenCV's older JSON writer prints integral reals as `1.`, which JSON
/// does not allow: a `.` after a digit and before a non-digit becomes `.0`
/// (outside strings).
fn repair_json_reals(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 64);
    let (mut quoted, mut escaped) = (false, false);
    let chars: Vec<char> = text.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        out.push(c);
        if quoted {
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => quoted = false,
                _ => {}
            }
            continue;
        }
        if c == '"' {
            quoted = true;
        } else if c == '.'
            && i > 0
            && chars[i - 1].is_ascii_digit()
            && !chars.get(i + 1).is_some_and(|n| n.is_ascii_digit())
        {
            out.push('0');
        }
    }
    out
}

fn parse_json(text: &str) -> Result<Entries> {
    let value: serde_json::Value =
        serde_json::from_str(&repair_json_reals(text)).map_err(|e| anyhow!("JSON: {e}"))?;
    let obj = value
        .as_object()
        .ok_or_else(|| anyhow!("the file is not a JSON object"))?;
    let mut entries = Entries::new();
    for (key, v) in obj {
        let node = match v {
            serde_json::Value::Number(n) => Node::Scalar(n.to_string()),
            serde_json::Value::String(s) => Node::Scalar(s.clone()),
            serde_json::Value::Object(m)
                if m.get("type_id").and_then(|t| t.as_str()) == Some("opencv-matrix") =>
            {
                Node::JsonMatrix(m.clone())
            }
            _ => Node::Other,
        };
        entries.insert(key.clone(), (node, key.clone()));
    }
    Ok(entries)
}

fn json_matrix(key: &str, m: &serde_json::Map<String, serde_json::Value>) -> Result<Matrix> {
    let count = |k: &str| {
        m.get(k)
            .and_then(|v| v.as_u64())
            .map(|v| v as usize)
            .ok_or_else(|| anyhow!("{key}.{k}: missing or not a count"))
    };
    let (rows, cols) = (count("rows")?, count("cols")?);
    let dt = m
        .get("dt")
        .and_then(|v| v.as_str())
        .ok_or_else(|| anyhow!("{key}.dt: missing or not a string"))?;
    check_dt(dt).map_err(|e| anyhow!("{key}.{e}"))?;
    let data = m
        .get("data")
        .and_then(|v| v.as_array())
        .ok_or_else(|| anyhow!("{key}.data: missing or not a list"))?
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_f64()
                .ok_or_else(|| anyhow!("{key}.data[{i}] = {v} is not a number"))
        })
        .collect::<Result<Vec<f64>>>()?;
    if Some(data.len()) != rows.checked_mul(cols) {
        bail!(
            "{key}.data holds {} values but rows × cols = {rows} × {cols}",
            data.len()
        );
    }
    Ok((rows, cols, data))
}

/// The matrix entry `key`, decoded, and where it is.
fn matrix(e: &Entries, key: &str) -> Result<(Matrix, String)> {
    match e.get(key) {
        Some((Node::YamlMatrix(f), at)) => Ok((yaml_matrix(at, f)?, at.clone())),
        Some((Node::JsonMatrix(m), at)) => Ok((json_matrix(key, m)?, at.clone())),
        Some((_, at)) => bail!("{at}: {key} must be an opencv-matrix"),
        None => bail!("no {key} entry"),
    }
}

/// The rig's four entries, checked.
fn calibration(e: &Entries) -> Result<Calibration> {
    let get = |k: &str| e.get(k).ok_or_else(|| anyhow!("no {k} entry"));
    let size = |k: &str| -> Result<u32> {
        match get(k)? {
            (Node::Scalar(s), at) => s
                .parse::<u32>()
                .ok()
                .filter(|v| (1..=65536).contains(v))
                .ok_or_else(|| anyhow!("{at}: {k} = {s} is not a pixel count in 1 to 65536")),
            (_, at) => bail!("{at}: {k} must be a number"),
        }
    };
    let (width_px, height_px) = (size("image_width")?, size("image_height")?);
    let ((rows, cols, k), at) = matrix(e, "camera_matrix")?;
    if (rows, cols) != (3, 3) {
        bail!("{at}: camera_matrix is {rows} × {cols}, expected 3 × 3");
    }
    let finite = |name: &str, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(anyhow!("{at}: {name}[{i}] = {} is not finite", v[i])),
        None => Ok(()),
    };
    finite("camera_matrix", &k)?;
    if k[1] != 0.0 || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
        bail!("{at}: camera_matrix must be [fx, 0, cx; 0, fy, cy; 0, 0, 1] (no skew), found {k:?}");
    }
    let ((rows, cols, d), at) = matrix(e, "distortion_coefficients")?;
    let finite = |name: &str, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(anyhow!("{at}: {name}[{i}] = {} is not finite", v[i])),
        None => Ok(()),
    };
    finite("distortion_coefficients", &d)?;
    let len = d.len();
    if (rows != 1 && cols != 1) || ![4, 5, 8, 12, 14].contains(&len) {
        bail!(
            "{at}: distortion_coefficients is {rows} × {cols}; expected a vector of 4, 5, 8, 12 or 14"
        );
    }
    if let Some(i) = (5..len).find(|&i| d[i] != 0.0) {
        bail!(
            "{at}: distortion_coefficients[{i}] = {}: the model supports k1, k2, p1, p2, k3 \
             only (the rational, thin-prism and tilt terms must be 0)",
            d[i]
        );
    }
    Ok(Calibration {
        width_px,
        height_px,
        fx_px: k[0],
        fy_px: k[4],
        cx_px: k[2],
        cy_px: k[5],
        dist: [d[0], d[1], d[2], d[3], d.get(4).copied().unwrap_or(0.0)],
    })
}

#[cfg(test)]
pub mod tests;
