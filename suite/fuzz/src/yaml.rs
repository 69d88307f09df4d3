//! Scenario inputs: valid shipped scenarios mutated in their structure (numbers at and past
//! every limit, types, keys, list sizes) and in their text (NaN spellings, duplicate keys,
//! deep nesting, alias bombs, encodings, byte noise).

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

use crate::Input;

/// The valid documents mutations start from, text and tree.
#[derive(Debug, Clone)]
pub struct Corpus {
    docs: Vec<(String, Value)>,
}

impl Corpus {
    /// Every `*.yaml` under `dir` (recursively), sorted by path so campaigns repeat.
    pub fn from_dir(dir: &std::path::Path) -> anyhow::Result<Corpus> {
        let mut files = Vec::new();
        collect(dir, &mut files)?;
        files.sort();
        let mut docs = Vec::new();
        for f in files {
            let text =
                std::fs::read_to_string(&f).map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))?;
            let tree: Value = serde_saphyr::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}: not a valid seed document: {e}", f.display()))?;
            docs.push((text, tree));
        }
        anyhow::ensure!(
            !docs.is_empty(),
            "{}: no .yaml seed documents",
            dir.display()
        );
        Ok(Corpus { docs })
    }

    /// Number of seed documents.
    pub fn len(&self) -> usize {
        self.docs.len()
    }

    /// True when there are none (never, for a corpus made by [`Corpus::from_dir`]).
    pub fn is_empty(&self) -> bool {
        self.docs.is_empty()
    }
}

fn collect(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) -> anyhow::Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    for entry in entries {
        let path = entry?.path();
        if path.is_dir() {
            collect(&path, out)?;
        } else if path.extension().is_some_and(|e| e == "yaml") {
            out.push(path);
        }
    }
    Ok(())
}

/// Numbers at and just past the schema's limits, and the extremes of every numeric type.
const EDGE_NUMBERS: &[f64] = &[
    0.0,
    -0.0,
    -1.0,
    1e-300,
    5e-324,
    1e300,
    -1e300,
    f64::MAX,
    1e30,
    0.02,
    0.019_999_999,
    0.5,
    0.500_000_1,
    45.0,
    45.000_001,
    86_400.0,
    86_400.001,
    9_007_199_254_740_993.0,
    18_446_744_073_709_551_615.0,
    -9_223_372_036_854_775_808.0,
];

/// Spellings of non-finite and odd numbers, put in the text in place of a number.
const ODD_NUMBER_TEXT: &[&str] = &[
    ".nan", ".NaN", "NaN", "nan", ".inf", "-.inf", "+.inf", "inf", "-inf", "1e999", "-1e999",
    "0x1F", "0o17", "1_000", "1e", "--1", "1.2.3", "~", "''", "\"5\"", "5e-400", "1e+", "+",
];

/// Largest input made [bytes]: a little past the scenario file limit, which a repeated body can
/// reach (rarely; `scripts/bad_inputs.py` checks the limit itself).
pub const MAX_INPUT_BYTES: usize = scenario::limits::MAX_SCENARIO_FILE_BYTES as usize + 4096;

/// Make input `index` of campaign `seed`.
pub fn input(corpus: &Corpus, rng: &mut ChaCha8Rng) -> Input {
    let (text, tree) = &corpus.docs[rng.random_range(0..corpus.docs.len())];
    let mut mutations = Vec::new();
    let rounds = rng.random_range(1..=3);
    // Structure first (on the tree), then text, so both kinds combine.
    let mut tree = tree.clone();
    let mut structural = false;
    for _ in 0..rounds {
        if rng.random_range(0..2) == 0 {
            mutations.push(mutate_tree(&mut tree, rng));
            structural = true;
        }
    }
    let mut bytes = if structural {
        if rng.random_range(0..4) == 0 {
            // JSON is YAML too: the flow style the block documents never use.
            serde_json::to_string(&tree)
                .unwrap_or_default()
                .into_bytes()
        } else {
            serde_saphyr::to_string(&tree)
                .unwrap_or_default()
                .into_bytes()
        }
    } else {
        text.clone().into_bytes()
    };
    let text_rounds = if structural {
        rng.random_range(0..=1)
    } else {
        rng.random_range(1..=3)
    };
    for _ in 0..text_rounds {
        mutations.push(mutate_text(&mut bytes, rng));
    }
    Input {
        bytes,
        ext: "yaml",
        mutations,
    }
}

/// What a node holds, as far as the mutations care.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Number,
    String,
    List,
    Map,
    Other,
}

/// One node of the tree: its JSON pointer (for `Value::pointer_mut`), its kind, and the key it
/// stands under when its parent is a map.
struct Node {
    pointer: String,
    kind: Kind,
    key: Option<String>,
}

/// Every node of `v`, depth first, for picking one at random.
fn nodes(v: &Value, pointer: &str, key: Option<&str>, out: &mut Vec<Node>) {
    let kind = match v {
        Value::Number(_) => Kind::Number,
        Value::String(_) => Kind::String,
        Value::Array(_) => Kind::List,
        Value::Object(_) => Kind::Map,
        Value::Bool(_) | Value::Null => Kind::Other,
    };
    out.push(Node {
        pointer: pointer.to_string(),
        kind,
        key: key.map(str::to_string),
    });
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                let escaped = k.replace('~', "~0").replace('/', "~1");
                nodes(c, &format!("{pointer}/{escaped}"), Some(k), out);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                nodes(c, &format!("{pointer}/{i}"), None, out);
            }
        }
        _ => {}
    }
}

/// A node chosen uniformly among those `want` keeps.
fn pick<'a>(
    rng: &mut ChaCha8Rng,
    all: &'a [Node],
    want: impl Fn(&Node) -> bool,
) -> Option<&'a Node> {
    let matching: Vec<&Node> = all.iter().filter(|n| want(n)).collect();
    if matching.is_empty() {
        None
    } else {
        Some(matching[rng.random_range(0..matching.len())])
    }
}

fn mutate_tree(tree: &mut Value, rng: &mut ChaCha8Rng) -> &'static str {
    let mut all = Vec::new();
    nodes(tree, "", None, &mut all);
    let is = |kind: Kind| move |n: &Node| n.kind == kind;
    let not_root = |n: &Node| !n.pointer.is_empty();
    match rng.random_range(0..8) {
        0 | 1 => {
            // A number at or past a limit, or scaled far from its value.
            let Some(n) = pick(rng, &all, is(Kind::Number)) else {
                return "tree: no number";
            };
            if let Some(v) = tree.pointer_mut(&n.pointer) {
                let x = v.as_f64().unwrap_or(1.0);
                let y = match rng.random_range(0..3) {
                    0 => EDGE_NUMBERS[rng.random_range(0..EDGE_NUMBERS.len())],
                    1 => x * [-1.0, 0.5, 2.0, 10.0, 1e6, 1e-6, 1e12][rng.random_range(0..7)],
                    _ => x + [1e-9, -1e-9, 1.0, -1.0][rng.random_range(0..4)],
                };
                *v = serde_json::Number::from_f64(y).map_or(Value::Null, Value::Number);
            }
            "tree: number at or past a limit"
        }
        2 => {
            // Another type where the schema wants this one.
            let Some(n) = pick(rng, &all, not_root) else {
                return "tree: empty";
            };
            if let Some(v) = tree.pointer_mut(&n.pointer) {
                *v = match rng.random_range(0..6) {
                    0 => Value::String("abc".into()),
                    1 => Value::Bool(true),
                    2 => Value::Null,
                    3 => Value::Array(vec![]),
                    4 => Value::Object(serde_json::Map::new()),
                    _ => Value::from(7),
                };
            }
            "tree: wrong type"
        }
        3 => {
            // Drop a key (required ones included).
            let Some(n) = pick(rng, &all, |n| n.key.is_some()) else {
                return "tree: no key";
            };
            let parent = &n.pointer[..n.pointer.rfind('/').unwrap_or(0)];
            if let (Some(k), Some(Value::Object(m))) = (&n.key, tree.pointer_mut(parent)) {
                m.remove(k);
            }
            "tree: key removed"
        }
        4 => {
            // A key misspelt, or one the schema does not have.
            let Some(n) = pick(rng, &all, is(Kind::Map)) else {
                return "tree: no map";
            };
            if let Some(Value::Object(m)) = tree.pointer_mut(&n.pointer) {
                let keys: Vec<String> = m.keys().cloned().collect();
                if !keys.is_empty() && rng.random_range(0..2) == 0 {
                    let k = &keys[rng.random_range(0..keys.len())];
                    if let Some(v) = m.remove(k) {
                        let mut typo: Vec<char> = k.chars().collect();
                        if typo.len() > 1 {
                            let i = rng.random_range(0..typo.len() - 1);
                            typo.swap(i, i + 1);
                        }
                        m.insert(typo.into_iter().collect(), v);
                    }
                } else {
                    m.insert("unexpected_key".into(), Value::from(1));
                }
            }
            "tree: key misspelt or unknown"
        }
        5 => {
            // A list emptied, cut, or grown to thousands of entries.
            let Some(n) = pick(rng, &all, is(Kind::List)) else {
                return "tree: no list";
            };
            if let Some(Value::Array(a)) = tree.pointer_mut(&n.pointer) {
                match rng.random_range(0..4) {
                    0 => a.clear(),
                    1 => {
                        a.pop();
                    }
                    2 if !a.is_empty() => {
                        let e = a[rng.random_range(0..a.len())].clone();
                        // As many as fit the input bound once written out.
                        let size = serde_json::to_vec(&e).map_or(1, |v| v.len().max(1));
                        let n =
                            [2, 10, 1000, 5000][rng.random_range(0..4)].min(MAX_INPUT_BYTES / size);
                        a.extend(std::iter::repeat_n(e, n));
                    }
                    _ => a.push(Value::from(0.5)),
                }
            }
            "tree: list size"
        }
        6 => {
            // A string emptied, made huge, made of odd characters, or pointed elsewhere.
            let Some(n) = pick(rng, &all, is(Kind::String)) else {
                return "tree: no string";
            };
            if let Some(v) = tree.pointer_mut(&n.pointer) {
                *v = Value::String(match rng.random_range(0..5) {
                    0 => String::new(),
                    1 => "x".repeat(20_000),
                    2 => "\u{0}\u{feff}é漢\u{202e}".into(),
                    3 => "../../../../etc/passwd".into(),
                    _ => "nowhere".into(),
                });
            }
            "tree: string"
        }
        _ => {
            // Two subtrees swapped.
            let (Some(a), Some(b)) = (pick(rng, &all, not_root), pick(rng, &all, not_root)) else {
                return "tree: empty";
            };
            let (va, vb) = (
                tree.pointer(&a.pointer).cloned(),
                tree.pointer(&b.pointer).cloned(),
            );
            if let (Some(va), Some(vb)) = (va, vb) {
                if let Some(x) = tree.pointer_mut(&a.pointer) {
                    *x = vb;
                }
                if let Some(x) = tree.pointer_mut(&b.pointer) {
                    *x = va;
                }
            }
            "tree: subtrees swapped"
        }
    }
}

/// Byte ranges of the numbers in `text` (ASCII digits with sign, dot and exponent).
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let starts =
            c.is_ascii_digit() || (c == b'-' && text.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (text[i - 1].is_ascii_alphanumeric() || text[i - 1] == b'_');
        if starts && !after_word {
            let s = i;
            i += 1;
            while i < text.len()
                && (text[i].is_ascii_digit() || matches!(text[i], b'.' | b'e' | b'E' | b'-' | b'+'))
            {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn line_starts(text: &[u8]) -> Vec<usize> {
    std::iter::once(0)
        .chain(
            text.iter()
                .enumerate()
                .filter(|(_, b)| **b == b'\n')
                .map(|(i, _)| i + 1),
        )
        .filter(|&i| i < text.len())
        .collect()
}

fn mutate_text(bytes: &mut Vec<u8>, rng: &mut ChaCha8Rng) -> &'static str {
    match rng.random_range(0..10) {
        0 | 1 => {
            let spans = number_spans(bytes);
            if spans.is_empty() {
                return "text: no number";
            }
            let (s, e) = spans[rng.random_range(0..spans.len())];
            let t = ODD_NUMBER_TEXT[rng.random_range(0..ODD_NUMBER_TEXT.len())];
            bytes.splice(s..e, t.bytes());
            "text: NaN, infinity or odd number spelling"
        }
        2 => {
            // A line repeated: duplicate keys in a map, or a list entry twice.
            let starts = line_starts(bytes);
            if starts.is_empty() {
                return "text: empty";
            }
            let k = rng.random_range(0..starts.len());
            let end = starts.get(k + 1).copied().unwrap_or(bytes.len());
            let line: Vec<u8> = bytes[starts[k]..end].to_vec();
            bytes.splice(end..end, line);
            "text: duplicate line (duplicate key)"
        }
        3 => {
            // Deep nesting, flow or block, in place of a value.
            let depth = [64, 300, 5_000, 100_000][rng.random_range(0..4)];
            let nest = match rng.random_range(0..3) {
                0 => format!("{}1{}", "[".repeat(depth), "]".repeat(depth)),
                1 => format!("{}1{}", "{a: ".repeat(depth), "}".repeat(depth)),
                _ => {
                    let mut s = String::from("\n");
                    // Block nesting costs its depth squared in indentation: 400 levels is
                    // 160 kB, past serde-saphyr's limits and within the input bound.
                    for d in 0..depth.min(400) {
                        s.push_str(&" ".repeat(2 * d + 2));
                        s.push_str("-\n");
                    }
                    s
                }
            };
            let spans = number_spans(bytes);
            let at = spans
                .get(rng.random_range(0..spans.len().max(1)))
                .copied()
                .unwrap_or((bytes.len(), bytes.len()));
            bytes.splice(at.0..at.1, nest.into_bytes());
            "text: deep nesting"
        }
        4 => {
            // An alias bomb: each level repeats the previous nine times.
            let mut bomb = String::from("bomb_0: &b0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n");
            for l in 1..12 {
                let p = l - 1;
                bomb.push_str(&format!(
                    "bomb_{l}: &b{l} [*b{p}, *b{p}, *b{p}, *b{p}, *b{p}, *b{p}, *b{p}, *b{p}, *b{p}]\n"
                ));
            }
            bytes.splice(0..0, bomb.into_bytes());
            "text: alias bomb"
        }
        5 => {
            // Noise: bytes flipped, inserted or removed.
            let n = rng.random_range(1..=8);
            for _ in 0..n {
                if bytes.is_empty() {
                    break;
                }
                let i = rng.random_range(0..bytes.len());
                match rng.random_range(0..3) {
                    0 => bytes[i] ^= 1 << rng.random_range(0..8),
                    1 => bytes.insert(i, rng.random::<u8>()),
                    _ => {
                        bytes.remove(i);
                    }
                }
            }
            "text: byte noise"
        }
        6 => {
            let cut = rng.random_range(0..=bytes.len());
            bytes.truncate(cut);
            "text: truncated"
        }
        7 => {
            // Encodings: BOM, UTF-16, NUL, invalid UTF-8, tabs, CRLF.
            match rng.random_range(0..6) {
                0 => {
                    bytes.splice(0..0, [0xEF, 0xBB, 0xBF]);
                }
                1 => {
                    let text = String::from_utf8_lossy(bytes).into_owned();
                    let mut u16s = vec![0xFF, 0xFE];
                    for unit in text.encode_utf16() {
                        u16s.extend(unit.to_le_bytes());
                    }
                    *bytes = u16s;
                }
                2 => {
                    let i = rng.random_range(0..=bytes.len());
                    bytes.insert(i, 0);
                }
                3 => {
                    let i = rng.random_range(0..=bytes.len());
                    bytes.splice(i..i, [0xC3, 0x28, 0xFF]);
                }
                4 => {
                    *bytes = String::from_utf8_lossy(bytes)
                        .replace("  ", "\t")
                        .into_bytes();
                }
                _ => {
                    *bytes = String::from_utf8_lossy(bytes)
                        .replace('\n', "\r\n")
                        .into_bytes();
                }
            }
            "text: encoding"
        }
        8 => {
            // A line moved to another indentation.
            let starts = line_starts(bytes);
            if starts.is_empty() {
                return "text: empty";
            }
            let k = starts[rng.random_range(0..starts.len())];
            let pad = [0, 1, 3, 8][rng.random_range(0..4)];
            let mut j = k;
            while j < bytes.len() && bytes[j] == b' ' {
                j += 1;
            }
            bytes.splice(k..j, std::iter::repeat_n(b' ', pad));
            "text: indentation"
        }
        _ => {
            // Huge documents: the whole body repeated, up to a little past the file limit.
            let copy = bytes.clone();
            for _ in 0..rng.random_range(2..50) {
                if bytes.len() + copy.len() > MAX_INPUT_BYTES {
                    break;
                }
                bytes.extend_from_slice(&copy);
            }
            "text: repeated body"
        }
    }
}
