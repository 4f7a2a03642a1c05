//! Input generation: a seeded generator, structure-aware TOML mutation and
//! byte-level image mutation.

use model::seed::{SplitMix, derive_seed};
use toml::{Table, Value};

/// The generator of input `k` under `seed`: every input is reproducible on
/// its own (`FUZZ_SEED`, index), whatever ran before it.
pub struct Rng(SplitMix);

impl Rng {
    pub fn for_input(seed: u64, k: u64) -> Rng {
        Rng(SplitMix(derive_seed(seed, k)))
    }

    pub fn below(&mut self, n: usize) -> usize {
        (self.0.next_u64() % n.max(1) as u64) as usize
    }

    pub fn chance(&mut self, p: f64) -> bool {
        self.0.uniform() < p
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.uniform()
    }

    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
}

/// The values a numeric field is replaced by.
fn special_float(rng: &mut Rng, v: f64) -> f64 {
    *rng.pick(&[
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        -0.0,
        0.0,
        1e300,
        -1e300,
        1e-300,
        -1.0,
        1e9,
        -1e9,
        v * 1e6,
        v * 1e-6,
        -v,
        v * 10.0,
        v + 1.0,
    ])
}

fn special_int(rng: &mut Rng, v: i64) -> i64 {
    *rng.pick(&[
        0,
        -1,
        1,
        i64::MAX,
        i64::MIN,
        1 << 40,
        65_537,
        v.saturating_mul(1000),
        v.saturating_neg(),
        v.saturating_add(1),
    ])
}

/// Every key path of a table (tables themselves included), in a fixed order.
fn paths(t: &Table, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    for (k, v) in t {
        prefix.push(k.clone());
        out.push(prefix.clone());
        if let Value::Table(inner) = v {
            paths(inner, prefix, out);
        }
        prefix.pop();
    }
}

fn parent_mut<'a>(t: &'a mut Table, path: &[String]) -> Option<&'a mut Table> {
    let mut cur = t;
    for k in &path[..path.len() - 1] {
        cur = cur.get_mut(k)?.as_table_mut()?;
    }
    Some(cur)
}

/// Every key name in the table, for checking that an error names a field.
pub fn key_names(t: &Table) -> Vec<String> {
    let mut all = Vec::new();
    paths(t, &mut Vec::new(), &mut all);
    all.into_iter().filter_map(|p| p.last().cloned()).collect()
}

/// One to three mutations of `base`, as TOML text, with the key names the
/// mutated file holds.
pub fn mutate_toml(base: &Table, rng: &mut Rng) -> (String, Vec<String>) {
    let mut t = base.clone();
    let mut duplicate = false;
    let mut names = key_names(base);
    for _ in 0..1 + rng.below(3) {
        let mut all = Vec::new();
        paths(&t, &mut Vec::new(), &mut all);
        if all.is_empty() {
            break;
        }
        let path = rng.pick(&all).clone();
        let Some(parent) = parent_mut(&mut t, &path) else {
            continue;
        };
        let key = path.last().unwrap().clone();
        match rng.below(12) {
            0..=6 => {
                let new = match parent.get(&key) {
                    Some(Value::Float(v)) => Value::Float(special_float(rng, *v)),
                    Some(Value::Integer(v)) => {
                        if rng.chance(0.5) {
                            Value::Integer(special_int(rng, *v))
                        } else {
                            Value::Float(special_float(rng, *v as f64))
                        }
                    }
                    Some(Value::Array(a)) => {
                        let mut a = a.clone();
                        if !a.is_empty() && rng.chance(0.7) {
                            let i = rng.below(a.len());
                            a[i] = Value::Float(special_float(rng, 1.0));
                        } else if rng.chance(0.5) {
                            a.pop();
                        } else {
                            a.push(Value::Float(1.0));
                        }
                        Value::Array(a)
                    }
                    Some(other) => other.clone(),
                    None => continue,
                };
                parent.insert(key, new);
            }
            7 => {
                parent.remove(&key);
            }
            8 => {
                let new = match rng.below(4) {
                    0 => Value::String("wide".into()),
                    1 => Value::Array(vec![Value::Integer(1), Value::Integer(2)]),
                    2 => Value::Boolean(true),
                    _ => Value::Table(Table::new()),
                };
                parent.insert(key, new);
            }
            9 => {
                parent.insert("bogus_field".into(), Value::Float(1.0));
                names.push("bogus_field".into());
            }
            10 => {
                // A whole section or value swapped for a number.
                parent.insert(key, Value::Integer(3));
            }
            _ => duplicate = true,
        }
    }
    let mut text = toml::to_string(&t).unwrap_or_default();
    if duplicate {
        let lines: Vec<&str> = text.lines().collect();
        let assigns: Vec<usize> = (0..lines.len())
            .filter(|&i| lines[i].contains(" = "))
            .collect();
        if !assigns.is_empty() {
            let i = *rng.pick(&assigns);
            let mut out: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            out.insert(i + 1, lines[i].to_string());
            text = out.join("\n");
        }
    }
    (text, names)
}

/// One to three mutations of a text file that is not TOML (an OpenCV
/// calibration, a points CSV): a number replaced by a special one, a line
/// deleted, repeated or swapped, a separator changed, garbage inserted,
/// the file cut short.
pub fn mutate_text(text: &str, rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for _ in 0..1 + rng.below(3) {
        if lines.is_empty() {
            break;
        }
        let i = rng.below(lines.len());
        match rng.below(9) {
            0..=2 => {
                // A number of line i replaced.
                let l = &lines[i];
                let starts: Vec<usize> = l
                    .char_indices()
                    .filter(|&(k, c)| {
                        (c.is_ascii_digit() || c == '-')
                            && (k == 0 || !l.as_bytes()[k - 1].is_ascii_alphanumeric())
                    })
                    .map(|(k, _)| k)
                    .collect();
                if let Some(&a) = starts.get(rng.below(starts.len().max(1))) {
                    let b = l[a + 1..]
                        .find(|c: char| !(c.is_ascii_alphanumeric() || "+-.".contains(c)))
                        .map_or(l.len(), |e| a + 1 + e);
                    let new = rng.pick(&[
                        "nan",
                        "inf",
                        "-inf",
                        "1e999",
                        "-1e309",
                        "0",
                        "-0",
                        "1e-320",
                        "99999999999999999999",
                        "-7",
                        "0x10",
                        "",
                        "1.5.3",
                    ]);
                    lines[i] = format!("{}{}{}", &l[..a], new, &l[b..]);
                }
            }
            3 => {
                lines.remove(i);
            }
            4 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            5 => {
                let j = rng.below(lines.len());
                lines.swap(i, j);
            }
            6 => {
                let sep = rng.pick(&[(",", ";"), (":", ""), ("[", ""), ("]", ""), (" ", "")]);
                lines[i] = lines[i].replacen(sep.0, sep.1, 1);
            }
            7 => {
                let junk = rng.pick(&[
                    "\u{0}",
                    "é€",
                    "\"",
                    "{",
                    "!!opencv-matrix",
                    "#",
                    "%YAML:1.0",
                ]);
                let l = &lines[i];
                let k = (0..=l.len())
                    .filter(|&k| l.is_char_boundary(k))
                    .nth(rng.below(l.chars().count() + 1))
                    .unwrap_or(0);
                lines[i] = format!("{}{}{}", &l[..k], junk, &l[k..]);
            }
            _ => {
                let keep = rng.below(lines.len());
                lines.truncate(keep);
            }
        }
    }
    let mut out = lines.join("\n");
    if rng.chance(0.8) {
        out.push('\n');
    }
    out
}

/// CRC-32 (IEEE), for PNG chunks whose contents a mutation rewrote.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Byte-level mutations of an encoded image: flipped bytes, truncation, and
/// (for PNG) a header declaring other dimensions with a valid CRC, the
/// decompression-bomb case.
pub fn mutate_image(bytes: &mut Vec<u8>, rng: &mut Rng) {
    match rng.below(4) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(bytes.len());
                bytes[i] ^= 1 << rng.below(8);
            }
        }
        1 => {
            let n = rng.below(bytes.len());
            bytes.truncate(n);
        }
        2 if bytes.starts_with(b"\x89PNG") && bytes.len() > 33 => {
            // IHDR: length(4) "IHDR"(4) width(4) height(4) … CRC over type + data.
            let dims: [u32; 2] = *rng.pick(&[
                [20_000, 20_000],
                [1 << 30, 1],
                [65_535, 65_535],
                [0, 10],
                [100_000, 3],
                [17, 1 << 20],
            ]);
            bytes[16..20].copy_from_slice(&dims[0].to_be_bytes());
            bytes[20..24].copy_from_slice(&dims[1].to_be_bytes());
            let crc = crc32(&bytes[12..29]);
            bytes[29..33].copy_from_slice(&crc.to_be_bytes());
        }
        _ => {
            let i = rng.below(bytes.len());
            let n = 1 + rng.below(16);
            bytes.splice(i..i, (0..n).map(|_| rng.next_u64() as u8));
        }
    }
}
