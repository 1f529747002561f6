//! A small deterministic mutator for the CI smoke run (`tests/corpus_replay.rs`): no libFuzzer, no
//! coverage feedback, no dependencies. A SplitMix64 PRNG (seeded with 0 by the test) drives
//! libFuzzer-style byte mutations (bit flips, interesting values 0/0xff/0x7f/0x80 and their 16/32/64-bit
//! and float forms, byte inserts/deletes, truncation, splices between seeds), plus mutations that keep
//! each target's byte layout so that most variants get past the first parsing gate:
//! - `Layout::Text` (JSON / TOML): number and string literals swapped for edge values, lines deleted,
//!   duplicated or swapped, syntax tokens inserted;
//! - `Layout::MavlinkMessage`: the 6-byte `[flags][id ×3][sysid][compid]` header and the payload are
//!   mutated separately (so the id stays meaningful), header/payload splices between seeds;
//! - `Layout::MavlinkFrames`: frames found in the datagram (v1 `0xFE`, v2 `0xFD`, signed or not) get a
//!   mutated header/payload/length/message id and a *recomputed* CRC, so they reach the decoder and
//!   `apply` (signatures are never recomputed: the signing invariant must still hold); frames are
//!   dropped, duplicated, reordered or spliced in from other seeds;
//! - `Layout::Protobuf` (`foxglove.PointCloud`, `data` is the last field): f32 edge values written at
//!   4-byte steps from the end, i.e. into the point coordinates.
use mavlink::dialects::common::MavMessage;
use mavlink::Message;

/// Largest input produced (libFuzzer's `-max_len` in scripts/fuzz).
pub const MAX_LEN: usize = 65536;

/// SplitMix64 (Steele, Lea, Flood 2014): tiny, fast, good enough for test-case generation.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        debug_assert!(n > 0);
        ((self.next_u64() >> 11) % n as u64) as usize
    }
    /// True with probability `1 / n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }
    pub fn byte(&mut self) -> u8 {
        self.next_u64() as u8
    }
    pub fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

/// How a target's bytes are laid out (which structure-aware mutations apply).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    Text,
    Protobuf,
    MavlinkFrames,
    MavlinkMessage,
}

/// The layout of a target of `crate::TARGETS`.
pub fn layout(target: &str) -> Layout {
    match target {
        "point_cloud" => Layout::Protobuf,
        "mavlink_frames" => Layout::MavlinkFrames,
        "mavlink_message" => Layout::MavlinkMessage,
        _ => Layout::Text, // track_json, mission_toml, runtime_config
    }
}

pub const INTERESTING_8: [u8; 7] = [0x00, 0xff, 0x7f, 0x80, 0x01, 0xfe, 0x40];

/// Multi-byte edge values, little endian: integer limits and the float values that broke or could
/// break decoders (NaN, ±inf, f32::MAX, 2^127 which overflows once rotated, -0, subnormals).
fn interesting_wide() -> Vec<Vec<u8>> {
    let mut v: Vec<Vec<u8>> = Vec::new();
    for x in [0u16, 0xffff, 0x7fff, 0x8000, 0x0100] {
        v.push(x.to_le_bytes().to_vec());
    }
    for x in [0u32, 0xffff_ffff, 0x7fff_ffff, 0x8000_0000, 0x0001_0000] {
        v.push(x.to_le_bytes().to_vec());
    }
    for x in [u64::MAX, i64::MAX as u64, 1u64 << 63] {
        v.push(x.to_le_bytes().to_vec());
    }
    v.extend(interesting_f32().iter().map(|x| x.to_le_bytes().to_vec()));
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -0.0, 1e308, f64::MIN_POSITIVE / 2.0, 2f64.powi(127)] {
        v.push(x.to_le_bytes().to_vec());
    }
    v
}

fn interesting_f32() -> [f32; 10] {
    [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, -f32::MAX, 2f32.powi(127), -0.0, f32::MIN_POSITIVE / 2.0, 1e30, 0.0]
}

/// One mutated variant of `seed` (`seeds` are all the target's seeds, for splices): 1 to 4 stacked
/// mutations as libFuzzer does, picked per `layout`. Deterministic for a given `rng` state.
pub fn mutate(rng: &mut Rng, layout: Layout, seed: &[u8], seeds: &[Vec<u8>]) -> Vec<u8> {
    let mut d = seed.to_vec();
    // Text inputs break at the first bad byte: fewer stacked mutations keep more of them parseable.
    let n = 1 + rng.below(if layout == Layout::Text { 2 } else { 4 });
    for _ in 0..n {
        match layout {
            Layout::Text if rng.one_in(2) => text_op(rng, &mut d, seeds),
            Layout::Protobuf if rng.one_in(3) => float_tail_op(rng, &mut d),
            Layout::MavlinkMessage if !rng.one_in(5) => mavlink_message_op(rng, &mut d, seeds),
            Layout::MavlinkFrames if !rng.one_in(3) => frames_op(rng, &mut d, seeds),
            _ => byte_op(rng, &mut d, seeds),
        }
    }
    d.truncate(MAX_LEN);
    d
}

/// Generic, layout-blind mutations (libFuzzer's MutationDispatcher, simplified).
pub fn byte_op(rng: &mut Rng, d: &mut Vec<u8>, seeds: &[Vec<u8>]) {
    let len = d.len();
    match rng.below(11) {
        0 if len > 0 => {
            let i = rng.below(len);
            d[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = rng.below(len);
            d[i] = *rng.pick(&INTERESTING_8);
        }
        2 if len > 0 => {
            let i = rng.below(len);
            d[i] = rng.byte();
        }
        3 => {
            let at = rng.below(len + 1);
            let k = 1 + rng.below(4);
            let bytes: Vec<u8> =
                (0..k).map(|_| if rng.one_in(2) { *rng.pick(&INTERESTING_8) } else { rng.byte() }).collect();
            d.splice(at..at, bytes);
        }
        4 if len > 0 => {
            let at = rng.below(len);
            let k = 1 + rng.below((len - at).min(8));
            d.drain(at..at + k);
        }
        5 if len > 0 => d.truncate(rng.below(len)),
        6 if len > 0 => {
            let i = rng.below(len);
            let delta = 1 + rng.below(35) as u8;
            d[i] = if rng.one_in(2) { d[i].wrapping_add(delta) } else { d[i].wrapping_sub(delta) };
        }
        7 => {
            let vals = interesting_wide();
            let v = rng.pick(&vals);
            overwrite(d, rng.below(len + 1), v);
        }
        8 if !seeds.is_empty() => {
            // Splice: a prefix of this input + a suffix of another seed.
            let other = rng.pick(seeds);
            let cut = rng.below(len + 1);
            let from = rng.below(other.len() + 1);
            d.truncate(cut);
            d.extend_from_slice(&other[from..]);
        }
        9 if len > 0 => {
            // Copy a range of the input to another place (insert).
            let a = rng.below(len);
            let k = 1 + rng.below((len - a).min(32));
            let chunk = d[a..a + k].to_vec();
            let at = rng.below(len + 1);
            d.splice(at..at, chunk);
        }
        10 if len > 0 && len <= 4096 => {
            let copy = d.clone();
            d.extend_from_slice(&copy);
        }
        _ => {
            // The op did not apply (empty input …): insert a random byte instead.
            let at = rng.below(len + 1);
            d.insert(at, rng.byte());
        }
    }
}

/// Overwrite bytes from `at` with `v`, growing the input where it runs past the end.
fn overwrite(d: &mut Vec<u8>, at: usize, v: &[u8]) {
    let at = at.min(d.len());
    if d.len() < at + v.len() {
        d.resize(at + v.len(), 0);
    }
    d[at..at + v.len()].copy_from_slice(v);
}

/// Edge-value literals for JSON and TOML (numbers the decoders must refuse or keep finite, and
/// strings/values of the wrong type).
const LITERALS: [&str; 34] = [
    "0", "-0", "-0.0", "1", "-1", "1e309", "-1e309", "1e-400", "1.7976931348623157e308", "NaN", "Infinity",
    "-Infinity", "nan", "inf", "-inf", "+nan", "18446744073709551616", "9223372036854775808",
    "-9223372036854775809", "4294967296", "0x7fffffffffffffff", "1979-05-27T07:32:00Z", "null", "true",
    "false", "[]", "{}", "\"\"", "''", "\"x\"", "[1, 2]", "[0, 0, 0]", "1_000", "3.4e38",
];
const TOKENS: [&str; 16] =
    ["[", "]", "{", "}", "=", ",", ":", "\"", "'", "\n", "#", ".", "[[", "]]", "\\", "\u{feff}"];
const STRINGS: [&str; 8] = ["", "x", "enu", "ned", "\\u0000", "é", "\\\"", "a very long string value, longer than any key"];

fn text_op(rng: &mut Rng, d: &mut Vec<u8>, seeds: &[Vec<u8>]) {
    match rng.below(7) {
        0 | 1 => {
            // A number literal → an edge value.
            let spans = number_spans(d);
            if spans.is_empty() {
                return byte_op(rng, d, seeds);
            }
            let (a, b) = *rng.pick(&spans);
            if rng.one_in(2) {
                d.splice(a..b, rng.pick(&LITERALS).bytes());
            } else {
                d.splice(a..b, plausible_number(rng).into_bytes());
            }
        }
        2 => {
            // A string's content → another one.
            let spans = string_spans(d);
            if spans.is_empty() {
                return byte_op(rng, d, seeds);
            }
            let (a, b) = *rng.pick(&spans);
            d.splice(a..b, rng.pick(&STRINGS).bytes());
        }
        3 => {
            // Delete, duplicate or swap whole lines (a key dropped, repeated, or moved to another table).
            let mut lines: Vec<Vec<u8>> = d.split(|&c| c == b'\n').map(|l| l.to_vec()).collect();
            if lines.len() < 2 {
                return byte_op(rng, d, seeds);
            }
            let i = rng.below(lines.len());
            match rng.below(3) {
                0 => {
                    lines.remove(i);
                }
                1 => {
                    let l = lines[i].clone();
                    lines.insert(rng.below(lines.len() + 1), l);
                }
                _ => {
                    let j = rng.below(lines.len());
                    lines.swap(i, j);
                }
            }
            *d = lines.join(&b'\n');
        }
        4 => {
            // A line from another seed (splice at line granularity).
            let other = rng.pick(seeds);
            let lines: Vec<&[u8]> = other.split(|&c| c == b'\n').collect();
            let l = rng.pick(&lines).to_vec();
            let at = line_starts(d);
            let at = *rng.pick(&at);
            d.splice(at..at, l.into_iter().chain([b'\n']));
        }
        5 => {
            let at = rng.below(d.len() + 1);
            d.splice(at..at, rng.pick(&TOKENS).bytes());
        }
        _ => {
            let at = rng.below(d.len() + 1);
            d.splice(at..at, rng.pick(&LITERALS).bytes());
        }
    }
}

/// A finite number of some magnitude, integer or float (a value the decoder should accept, so the
/// checks after it run on other values than the seed's).
fn plausible_number(rng: &mut Rng) -> String {
    let sign = if rng.one_in(3) { "-" } else { "" };
    let mag = 10f64.powi(rng.below(10) as i32 - 3);
    let x = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * mag;
    match rng.below(3) {
        0 => format!("{sign}{}", x.round() as u64),
        1 => format!("{sign}{x:.3}"),
        _ => format!("{sign}{x:e}"),
    }
}

fn line_starts(d: &[u8]) -> Vec<usize> {
    let mut v = vec![0];
    v.extend(d.iter().enumerate().filter(|(_, &c)| c == b'\n').map(|(i, _)| i + 1));
    v
}

/// Byte spans of number-like tokens (a digit, optionally after a sign, then digits . e E + - _).
fn number_spans(d: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut i = 0;
    while i < d.len() {
        let starts = d[i].is_ascii_digit() || (d[i] == b'-' && d.get(i + 1).is_some_and(|c| c.is_ascii_digit()));
        let in_word = i > 0 && (d[i - 1].is_ascii_alphanumeric() || d[i - 1] == b'_');
        if starts && !in_word {
            let a = i;
            i += 1;
            while i < d.len() && (d[i].is_ascii_digit() || b".eE+-_".contains(&d[i])) {
                i += 1;
            }
            v.push((a, i));
        } else {
            i += 1;
        }
    }
    v
}

/// Byte spans of the contents of "double-quoted" strings on one line.
fn string_spans(d: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut open: Option<usize> = None;
    for (i, &c) in d.iter().enumerate() {
        match (c, open) {
            (b'"', None) => open = Some(i + 1),
            (b'"', Some(a)) => {
                v.push((a, i));
                open = None;
            }
            (b'\n', _) => open = None,
            _ => {}
        }
    }
    v
}

/// PointCloud: `data` (the points) is the last field, so 4-byte steps back from the end land on f32
/// coordinates; write an edge float there.
fn float_tail_op(rng: &mut Rng, d: &mut Vec<u8>) {
    if d.len() < 4 {
        return;
    }
    let k = 1 + rng.below((d.len() / 4).min(16));
    let at = d.len() - 4 * k;
    let v = *rng.pick(&interesting_f32());
    d[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

/// `mavlink_message` input: `[flags][id ×3][sysid][compid][payload…]`.
fn mavlink_message_op(rng: &mut Rng, d: &mut Vec<u8>, seeds: &[Vec<u8>]) {
    if d.len() < 6 {
        d.resize(6, 0);
    }
    let mut payload = d.split_off(6);
    match rng.below(6) {
        0 => {
            // Version / any-id flags: the four combinations, or a random byte.
            d[0] = if rng.one_in(4) { rng.byte() } else { *rng.pick(&[0x00, 0x40, 0x80, 0xc0]) };
        }
        1 => {
            // Another message id: one the companion folds, a random common-dialect-sized one, or 24 bits.
            let id: u32 = match rng.below(3) {
                0 => {
                    d[0] &= !0x40;
                    rng.below(4) as u32
                }
                1 => {
                    d[0] |= 0x40;
                    rng.below(512) as u32
                }
                _ => {
                    d[0] |= 0x40;
                    rng.next_u64() as u32 & 0xff_ffff
                }
            };
            d[1..4].copy_from_slice(&id.to_le_bytes()[..3]);
        }
        2 => {
            let i = 4 + rng.below(2);
            d[i] = if rng.one_in(2) { *rng.pick(&INTERESTING_8) } else { rng.byte() };
        }
        3 => {
            // Header of this seed + payload of another (the wrong length / layout for the id).
            let other = rng.pick(seeds);
            payload = other.get(6..).unwrap_or(&[]).to_vec();
        }
        4 if payload.len() >= 4 => {
            // A float field (payload fields are packed, 4-byte aligned for f32/u32).
            let k = rng.below(payload.len() / 4);
            let v = *rng.pick(&interesting_f32());
            payload[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
        }
        _ => byte_op(rng, &mut payload, &[]),
    }
    d.extend_from_slice(&payload);
}

/// X.25 / CRC-16/MCRF4XX, as MAVLink computes it.
pub fn crc_x25(bytes: &[u8], extra: u8) -> u16 {
    let mut crc: u16 = 0xffff;
    for &b in bytes.iter().chain([extra].iter()) {
        let mut tmp = b ^ (crc as u8);
        tmp ^= tmp << 4;
        crc = (crc >> 8) ^ ((tmp as u16) << 8) ^ ((tmp as u16) << 3) ^ ((tmp as u16) >> 4);
    }
    crc
}

/// A MAVLink frame found in a datagram.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    v2: bool,
    /// Header without the magic byte: v1 `[len, seq, sys, comp, id]`, v2 `[len, incompat, compat, seq,
    /// sys, comp, id ×3]`.
    header: Vec<u8>,
    payload: Vec<u8>,
    /// 13 bytes when signed (v2, incompat flag 1), kept as found.
    signature: Vec<u8>,
}

impl Frame {
    fn msg_id(&self) -> u32 {
        if self.v2 {
            u32::from_le_bytes([self.header[6], self.header[7], self.header[8], 0])
        } else {
            self.header[4] as u32
        }
    }
    fn set_msg_id(&mut self, id: u32) {
        if self.v2 {
            self.header[6..9].copy_from_slice(&id.to_le_bytes()[..3]);
        } else {
            self.header[4] = id as u8;
        }
    }
    /// The frame's bytes with a correct length byte and CRC for its (possibly mutated) contents.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = vec![if self.v2 { 0xfd } else { 0xfe }];
        let mut header = self.header.clone();
        header[0] = self.payload.len().min(255) as u8;
        out.extend_from_slice(&header);
        out.extend_from_slice(&self.payload[..self.payload.len().min(255)]);
        let crc = crc_x25(&out[1..], MavMessage::extra_crc(self.msg_id()));
        out.extend_from_slice(&crc.to_le_bytes());
        out.extend_from_slice(&self.signature);
        out
    }
}

/// The well-formed frames (CRC not checked) of a datagram, in order; bytes between them are skipped.
pub fn parse_frames(d: &[u8]) -> Vec<Frame> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < d.len() {
        let (v2, hlen) = match d[i] {
            0xfd => (true, 9),
            0xfe => (false, 5),
            _ => {
                i += 1;
                continue;
            }
        };
        let Some(&len) = d.get(i + 1) else { break };
        let signed = v2 && d.get(i + 2).is_some_and(|f| f & 1 != 0);
        let total = 1 + hlen + len as usize + 2 + if signed { 13 } else { 0 };
        if i + total > d.len() {
            i += 1;
            continue;
        }
        let p0 = i + 1 + hlen;
        let p1 = p0 + len as usize;
        out.push(Frame {
            v2,
            header: d[i + 1..p0].to_vec(),
            payload: d[p0..p1].to_vec(),
            signature: d[p1 + 2..i + total].to_vec(),
        });
        i += total;
    }
    out
}

/// `mavlink_frames`: mutate inside frames and re-CRC them, or rearrange whole frames.
fn frames_op(rng: &mut Rng, d: &mut Vec<u8>, seeds: &[Vec<u8>]) {
    let mut frames = parse_frames(d);
    if frames.is_empty() {
        // Nothing frame-shaped left: start from a frame of another seed.
        frames = parse_frames(rng.pick(seeds).as_slice());
        if frames.is_empty() {
            return byte_op(rng, d, seeds);
        }
    }
    let i = rng.below(frames.len());
    match rng.below(9) {
        0 | 1 => {
            let f = &mut frames[i];
            if f.payload.len() >= 4 && rng.one_in(2) {
                let k = rng.below(f.payload.len() / 4);
                let v = *rng.pick(&interesting_f32());
                f.payload[4 * k..4 * k + 4].copy_from_slice(&v.to_le_bytes());
            } else {
                byte_op(rng, &mut f.payload, &[]);
            }
        }
        2 => {
            // Header bytes after the length: flags, seq, sysid, compid, id.
            let f = &mut frames[i];
            let j = 1 + rng.below(f.header.len() - 1);
            f.header[j] = if rng.one_in(2) { *rng.pick(&INTERESTING_8) } else { rng.byte() };
        }
        3 => {
            // Another message id (the folded ones most of the time); the payload no longer matches.
            let id = if rng.one_in(3) { rng.below(512) as u32 } else { *rng.pick(&crate::MAVLINK_USED_IDS) };
            frames[i].set_msg_id(id);
        }
        4 => {
            // MAVLink 2 trims trailing zero bytes; shorter and longer payloads (extensions).
            let f = &mut frames[i];
            if rng.one_in(2) {
                let n = rng.below(f.payload.len() + 1);
                f.payload.truncate(n);
            } else {
                let k = 1 + rng.below(16);
                f.payload.extend((0..k).map(|_| rng.byte()));
            }
        }
        5 => {
            // Signed ↔ unsigned: strip the signature (and its flag), or claim one with garbage bytes.
            let f = &mut frames[i];
            if f.v2 {
                if f.signature.is_empty() {
                    f.header[1] |= 1;
                    f.signature = (0..13).map(|_| rng.byte()).collect();
                } else {
                    f.header[1] &= !1;
                    f.signature.clear();
                }
            }
        }
        6 => {
            frames.remove(i);
        }
        7 => {
            let f = frames[i].clone();
            frames.insert(rng.below(frames.len() + 1), f);
        }
        _ => {
            // A frame of another seed at a random position.
            let other = parse_frames(rng.pick(seeds).as_slice());
            if !other.is_empty() {
                let f = rng.pick(&other).clone();
                frames.insert(rng.below(frames.len() + 1), f);
            }
        }
    }
    *d = frames.iter().flat_map(Frame::encode).collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rng_and_the_mutations_are_deterministic() {
        let seeds = vec![b"{\"stamp\": 1.0, \"position\": [0, 0, 0]}".to_vec(), b"a = 1\nb = \"x\"\n".to_vec()];
        let run = || {
            let mut rng = Rng::new(0);
            (0..200).map(|i| mutate(&mut rng, Layout::Text, &seeds[i % 2], &seeds)).collect::<Vec<_>>()
        };
        assert_eq!(run(), run());
        assert_eq!(Rng::new(0).next_u64(), 0xe220_a839_7b1d_cdaf); // SplitMix64 reference value for seed 0
    }

    #[test]
    fn frames_round_trip_with_their_crc() {
        // A MAVLink 2 HEARTBEAT from the committed corpus: re-encoding it reproduces it byte for byte.
        let hb = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/corpus/mavlink_frames/heartbeat_loiter"))
            .unwrap();
        let frames = parse_frames(&hb);
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].encode(), hb);
    }
}
