//! A small PNG reader: chunk CRCs, IHDR, zlib (header, inflate, Adler-32), the row filters.
//! 8-bit greyscale, grey+alpha, RGB and RGBA, not interlaced: what the figures are (plotters'
//! bitmap encoder writes 8-bit RGB). Written here because the workspace has no PNG decoder among
//! this crate's dependencies.

pub struct Image {
    pub width: u32,
    pub height: u32,
    pub channels: usize,
    /// Row-major, `channels` bytes per pixel.
    pub pixels: Vec<u8>,
}

const SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn be32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}

/// A chunk: its type and its data.
type Chunk<'a> = ([u8; 4], &'a [u8]);

/// The chunks of `bytes`, CRCs checked.
fn chunks(bytes: &[u8]) -> Result<Vec<Chunk<'_>>, String> {
    if bytes.len() < 8 || bytes[..8] != SIGNATURE {
        return Err("no PNG signature".into());
    }
    let mut out = Vec::new();
    let mut at = 8;
    loop {
        if at + 12 > bytes.len() {
            return Err(format!("truncated chunk header at byte {at}"));
        }
        let len = be32(&bytes[at..]) as usize;
        let end = at + 12 + len;
        if end > bytes.len() {
            return Err(format!("chunk at byte {at} runs past the end of the file"));
        }
        let kind: [u8; 4] = bytes[at + 4..at + 8].try_into().unwrap();
        let data = &bytes[at + 8..at + 8 + len];
        if crc32(&bytes[at + 4..at + 8 + len]) != be32(&bytes[at + 8 + len..]) {
            return Err(format!(
                "CRC mismatch in {} chunk at byte {at}",
                String::from_utf8_lossy(&kind)
            ));
        }
        out.push((kind, data));
        at = end;
        if &kind == b"IEND" {
            if at != bytes.len() {
                return Err("bytes after IEND".into());
            }
            return Ok(out);
        }
    }
}

/// `bytes` with every chunk's CRC recomputed (to reach the checks behind the CRC).
pub fn recompute_crcs(bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let mut at = 8;
    while at + 12 <= out.len() {
        let len = be32(&out[at..]) as usize;
        if at + 12 + len > out.len() {
            break;
        }
        let crc = crc32(&out[at + 4..at + 8 + len]);
        out[at + 8 + len..at + 12 + len].copy_from_slice(&crc.to_be_bytes());
        at += 12 + len;
    }
    out
}

pub fn decode(bytes: &[u8]) -> Result<Image, String> {
    let chunks = chunks(bytes)?;
    let (kind, ihdr) = chunks[0];
    if &kind != b"IHDR" || ihdr.len() != 13 {
        return Err("the first chunk is not a 13-byte IHDR".into());
    }
    let (width, height) = (be32(&ihdr[0..]), be32(&ihdr[4..]));
    let (depth, colour, compression, filter, interlace) =
        (ihdr[8], ihdr[9], ihdr[10], ihdr[11], ihdr[12]);
    if width == 0 || height == 0 {
        return Err(format!("empty image {width}×{height}"));
    }
    let channels = match colour {
        0 => 1,
        4 => 2,
        2 => 3,
        6 => 4,
        _ => return Err(format!("colour type {colour} not supported by this reader")),
    };
    if depth != 8 || compression != 0 || filter != 0 || interlace != 0 {
        return Err(format!(
            "bit depth {depth}, compression {compression}, filter {filter}, interlace {interlace}: \
             not supported by this reader"
        ));
    }
    let zlib: Vec<u8> = chunks
        .iter()
        .filter(|(k, _)| k == b"IDAT")
        .flat_map(|(_, d)| d.iter().copied())
        .collect();
    let stride = width as usize * channels;
    let raw_len = height as usize * (1 + stride);
    let raw = zlib_decompress(&zlib, raw_len)?;
    if raw.len() != raw_len {
        return Err(format!(
            "image data is {} bytes, IHDR implies {raw_len}",
            raw.len()
        ));
    }
    let mut pixels = vec![0u8; height as usize * stride];
    for y in 0..height as usize {
        let kind = raw[y * (1 + stride)];
        let line = &raw[y * (1 + stride) + 1..(y + 1) * (1 + stride)];
        let (done, row) = pixels.split_at_mut(y * stride);
        let prev = if y == 0 {
            None
        } else {
            Some(&done[(y - 1) * stride..])
        };
        let row = &mut row[..stride];
        for x in 0..stride {
            let a = if x >= channels { row[x - channels] } else { 0 };
            let b = prev.map_or(0, |p| p[x]);
            let c = if x >= channels {
                prev.map_or(0, |p| p[x - channels])
            } else {
                0
            };
            let predictor = match kind {
                0 => 0,
                1 => a,
                2 => b,
                3 => ((u16::from(a) + u16::from(b)) / 2) as u8,
                4 => {
                    let p = i16::from(a) + i16::from(b) - i16::from(c);
                    let (pa, pb, pc) = (
                        (p - i16::from(a)).abs(),
                        (p - i16::from(b)).abs(),
                        (p - i16::from(c)).abs(),
                    );
                    if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    }
                }
                _ => return Err(format!("row {y}: filter type {kind}")),
            };
            row[x] = line[x].wrapping_add(predictor);
        }
    }
    Ok(Image {
        width,
        height,
        channels,
        pixels,
    })
}

fn zlib_decompress(data: &[u8], limit: usize) -> Result<Vec<u8>, String> {
    if data.len() < 6 {
        return Err("zlib stream too short".into());
    }
    let (cmf, flg) = (data[0], data[1]);
    if cmf & 0x0f != 8 || (u16::from(cmf) << 8 | u16::from(flg)) % 31 != 0 || flg & 0x20 != 0 {
        return Err(format!("bad zlib header {cmf:#04x} {flg:#04x}"));
    }
    let mut bits = Bits {
        data,
        pos: 2,
        buf: 0,
        count: 0,
    };
    let out = inflate(&mut bits, limit)?;
    let at = bits.pos;
    if at + 4 > data.len() {
        return Err("zlib stream lacks its Adler-32".into());
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &out {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    if (b << 16 | a) != be32(&data[at..]) {
        return Err("Adler-32 mismatch".into());
    }
    Ok(out)
}

struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    buf: u64,
    count: u32,
}

impl Bits<'_> {
    fn take(&mut self, n: u32) -> Result<u32, String> {
        while self.count < n {
            let byte = *self.data.get(self.pos).ok_or("deflate stream ends early")?;
            self.buf |= u64::from(byte) << self.count;
            self.pos += 1;
            self.count += 8;
        }
        let v = (self.buf & ((1u64 << n) - 1)) as u32;
        self.buf >>= n;
        self.count -= n;
        Ok(v)
    }
}

/// A canonical Huffman code: codes per length, symbols in code order.
struct Huffman {
    count: [u16; 16],
    symbol: Vec<u16>,
}

impl Huffman {
    fn new(lengths: &[u8]) -> Result<Huffman, String> {
        let mut count = [0u16; 16];
        for &l in lengths {
            count[l as usize] += 1;
        }
        let mut left: i32 = 1;
        for &c in &count[1..] {
            left = 2 * left - i32::from(c);
            if left < 0 {
                return Err("over-subscribed Huffman code".into());
            }
        }
        let mut offs = [0u16; 16];
        for l in 1..15 {
            offs[l + 1] = offs[l] + count[l];
        }
        let mut symbol = vec![0u16; lengths.len()];
        for (s, &l) in lengths.iter().enumerate() {
            if l != 0 {
                symbol[offs[l as usize] as usize] = s as u16;
                offs[l as usize] += 1;
            }
        }
        count[0] = 0;
        Ok(Huffman { count, symbol })
    }

    fn decode(&self, bits: &mut Bits<'_>) -> Result<u16, String> {
        let (mut code, mut first, mut index) = (0i32, 0i32, 0i32);
        for len in 1..16 {
            code |= bits.take(1)? as i32;
            let count = i32::from(self.count[len]);
            if code - first < count {
                return Ok(self.symbol[(index + code - first) as usize]);
            }
            index += count;
            first = (first + count) << 1;
            code <<= 1;
        }
        Err("invalid Huffman code".into())
    }
}

const LEN_BASE: [u16; 29] = [
    3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131,
    163, 195, 227, 258,
];
const LEN_EXTRA: [u8; 29] = [
    0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
];
const DIST_BASE: [u16; 30] = [
    1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537,
    2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577,
];
const DIST_EXTRA: [u8; 30] = [
    0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13,
    13,
];

/// RFC 1951; stops with an error once the output would exceed `limit` bytes.
fn inflate(bits: &mut Bits<'_>, limit: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(limit);
    loop {
        let last = bits.take(1)?;
        match bits.take(2)? {
            0 => {
                // Stored: drop the rest of the current byte.
                bits.buf = 0;
                bits.count = 0;
                let at = bits.pos;
                let header = bits.data.get(at..at + 4).ok_or("stored block header cut")?;
                let len = u16::from_le_bytes([header[0], header[1]]);
                let nlen = u16::from_le_bytes([header[2], header[3]]);
                if len != !nlen {
                    return Err("stored block length check".into());
                }
                let block = bits
                    .data
                    .get(at + 4..at + 4 + len as usize)
                    .ok_or("stored block cut")?;
                out.extend_from_slice(block);
                bits.pos = at + 4 + len as usize;
            }
            1 => {
                let mut lengths = [0u8; 288];
                lengths[..144].fill(8);
                lengths[144..256].fill(9);
                lengths[256..280].fill(7);
                lengths[280..].fill(8);
                let lit = Huffman::new(&lengths)?;
                let dist = Huffman::new(&[5u8; 30])?;
                codes(bits, &lit, &dist, &mut out, limit)?;
            }
            2 => {
                let nlit = bits.take(5)? as usize + 257;
                let ndist = bits.take(5)? as usize + 1;
                let ncode = bits.take(4)? as usize + 4;
                const ORDER: [usize; 19] = [
                    16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
                ];
                let mut code_lengths = [0u8; 19];
                for &i in &ORDER[..ncode] {
                    code_lengths[i] = bits.take(3)? as u8;
                }
                let code = Huffman::new(&code_lengths)?;
                let mut lengths = vec![0u8; nlit + ndist];
                let mut i = 0;
                while i < nlit + ndist {
                    let sym = code.decode(bits)?;
                    let (value, repeat) = match sym {
                        0..=15 => (sym as u8, 1),
                        16 => {
                            let prev = *lengths[..i]
                                .last()
                                .ok_or("repeat with no previous length")?;
                            (prev, 3 + bits.take(2)? as usize)
                        }
                        17 => (0, 3 + bits.take(3)? as usize),
                        _ => (0, 11 + bits.take(7)? as usize),
                    };
                    if i + repeat > nlit + ndist {
                        return Err("code lengths overrun".into());
                    }
                    lengths[i..i + repeat].fill(value);
                    i += repeat;
                }
                if lengths[256] == 0 {
                    return Err("no end-of-block code".into());
                }
                let lit = Huffman::new(&lengths[..nlit])?;
                let dist = Huffman::new(&lengths[nlit..])?;
                codes(bits, &lit, &dist, &mut out, limit)?;
            }
            _ => return Err("reserved block type 3".into()),
        }
        if out.len() > limit {
            return Err(format!(
                "image data longer than the {limit} bytes IHDR implies"
            ));
        }
        if last == 1 {
            return Ok(out);
        }
    }
}

fn codes(
    bits: &mut Bits<'_>,
    lit: &Huffman,
    dist: &Huffman,
    out: &mut Vec<u8>,
    limit: usize,
) -> Result<(), String> {
    loop {
        let sym = lit.decode(bits)? as usize;
        if sym < 256 {
            out.push(sym as u8);
        } else if sym == 256 {
            return Ok(());
        } else {
            let s = sym - 257;
            if s >= 29 {
                return Err(format!("length symbol {sym}"));
            }
            let len = LEN_BASE[s] as usize + bits.take(u32::from(LEN_EXTRA[s]))? as usize;
            let d = dist.decode(bits)? as usize;
            if d >= 30 {
                return Err(format!("distance symbol {d}"));
            }
            let back = DIST_BASE[d] as usize + bits.take(u32::from(DIST_EXTRA[d]))? as usize;
            if back > out.len() {
                return Err("distance before the start of the data".into());
            }
            for _ in 0..len {
                out.push(out[out.len() - back]);
            }
        }
        if out.len() > limit {
            return Err(format!(
                "image data longer than the {limit} bytes IHDR implies"
            ));
        }
    }
}

/// An 8-bit RGB PNG with stored (uncompressed) deflate blocks: a known-blank image for the
/// test of the figure check.
pub fn encode_stored(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    let stride = width as usize * 3;
    let mut raw = Vec::with_capacity(height as usize * (stride + 1));
    for row in rgb.chunks_exact(stride) {
        raw.push(0);
        raw.extend_from_slice(row);
    }
    let mut zlib = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = raw.chunks(65_535).collect();
    for (i, block) in blocks.iter().enumerate() {
        zlib.push(u8::from(i + 1 == blocks.len()));
        let len = block.len() as u16;
        zlib.extend_from_slice(&len.to_le_bytes());
        zlib.extend_from_slice(&(!len).to_le_bytes());
        zlib.extend_from_slice(block);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &x in &raw {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    zlib.extend_from_slice(&(b << 16 | a).to_be_bytes());
    let mut out = SIGNATURE.to_vec();
    let mut chunk = |kind: &[u8; 4], data: &[u8]| {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let start = out.len();
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        let crc = crc32(&out[start..]);
        out.extend_from_slice(&crc.to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &zlib);
    chunk(b"IEND", &[]);
    out
}
