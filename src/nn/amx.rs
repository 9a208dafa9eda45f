//! Matrix products on the AMX tile units of recent Intel CPUs, at nearly f32 accuracy.
//!
//! A tile unit multiplies bf16 matrices into f32 accumulators far faster than the core's f32
//! FMA units (2.7–3.1 TFLOP/s measured on one core here with the tiles in registers, against
//! a peak of 166 GFLOP/s), but bf16 keeps only 8 bits of mantissa. Products of rounded
//! operands cost the double pendulum's training 5–6 % of its validation loss (`p2t train`, the
//! data of seed 1's trials 2 and 4: 21.1 and 14.1 against f32's 20.0 and 13.3). So every
//! operand is split into two bf16 parts, `x = hi + lo` (16 bits together), and a product is
//! taken as `hi·hi + hi·lo + lo·hi`: three tile products, the dropped `lo·lo` below f32's own
//! rounding (the same split, emulated in f32: 20.6 and 13.4).
//!
//! Operands are packed into the tile layout first: `A` into 16 × 32 blocks of bf16, `B` into
//! the pair-interleaved ("VNNI") 16 × 16 × 2 blocks the unit reads, both zero-padded to whole
//! blocks. A 32 × 32 block of `C` lives in four tile registers while the `k` blocks stream
//! through the other four. Tile loads, not products, set the pace (see [`accumulate_split`]):
//! on the two-link nets' products this takes 0.53–0.79 of the FMA kernels' time, packing
//! included. The results are deterministic (the unit's order of accumulation is fixed), but
//! differ in the last bits from the FMA path's, so which path a process takes is fixed when
//! it starts ([`super::MatmulKernels::in_use`]).

use std::arch::asm;
use std::arch::x86_64::*;
use std::cell::RefCell;
use std::sync::OnceLock;

/// Rows of a tile, and `f32` columns of an accumulator tile.
const TILE: usize = 16;
/// bf16 values along `k` in one tile row (64 bytes).
const KBLOCK: usize = 32;
/// bf16 values in one packed tile (1 KiB).
const TILE_LEN: usize = TILE * KBLOCK;

/// Whether this process may use the tile units: the CPU has AMX-TILE and AMX-BF16 and the
/// kernel granted the permission to use their state. Asked once.
pub(crate) fn available() -> bool {
    static AVAILABLE: OnceLock<bool> = OnceLock::new();
    *AVAILABLE.get_or_init(|| {
        std::arch::is_x86_feature_detected!("avx512bw")
            && cpu_has_amx_bf16()
            && request_tile_permission()
    })
}

fn cpu_has_amx_bf16() -> bool {
    // CPUID leaf 7, sub-leaf 0: EDX bit 22 is AMX-BF16, bit 24 AMX-TILE.
    let leaf = std::arch::x86_64::__cpuid_count(7, 0);
    leaf.edx & (1 << 22) != 0 && leaf.edx & (1 << 24) != 0
}

/// `arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`: Linux hands the tile state out only
/// on request (it enlarges every context switch's save area). Elsewhere the answer is no.
fn request_tile_permission() -> bool {
    if !cfg!(target_os = "linux") {
        return false;
    }
    const SYS_ARCH_PRCTL: i64 = 158;
    const ARCH_REQ_XCOMP_PERM: i64 = 0x1023;
    const XFEATURE_XTILEDATA: i64 = 18;
    let ret: i64;
    // SAFETY: a plain system call with integer arguments; it reads and writes no memory.
    unsafe {
        asm!(
            "syscall",
            inlateout("rax") SYS_ARCH_PRCTL => ret,
            in("rdi") ARCH_REQ_XCOMP_PERM,
            in("rsi") XFEATURE_XTILEDATA,
            lateout("rcx") _,
            lateout("r11") _,
            options(nostack),
        );
    }
    ret == 0
}

/// Packed operands, kept per thread so that repeated products of the same shapes allocate
/// nothing.
#[derive(Default)]
struct Scratch {
    a_hi: Vec<u16>,
    a_lo: Vec<u16>,
    b_hi: Vec<u16>,
    b_lo: Vec<u16>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// `C ← op(A) · op(B) + beta · C` (`beta` 0 or 1) with the layout conventions of
/// [`sgemm`](super::gemm::sgemm), on the tile units. Only call when [`available`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm(
    trans_a: bool,
    trans_b: bool,
    (m, k, n): (usize, usize, usize),
    a: &[f32],
    b: &[f32],
    accumulate: bool,
    c: &mut [f32],
) {
    assert!(available(), "amx::gemm without the tile units");
    assert!(c.len() >= m * n, "amx::gemm: C holds {} < {m}×{n}", c.len());
    let (mp, kp, np) = (
        m.next_multiple_of(2 * TILE),
        k.next_multiple_of(KBLOCK),
        n.next_multiple_of(2 * TILE),
    );
    SCRATCH.with_borrow_mut(|s| {
        // `op(A)` (`m × k`) into 16 × 32 tiles, tile `(row block i, k block q)` at
        // `(i · kp/32 + q) · 512`.
        let a = Operand {
            values: a,
            outer: m,
            k,
            outer_major: !trans_a,
        };
        pack(
            a,
            (mp, kp),
            [a_tile_rows, a_tile_columns],
            &mut s.a_hi,
            &mut s.a_lo,
        );
        // `op(B)` (`k × n`) into pair-interleaved tiles: tile `(column block j, k block q)` at
        // `(j · kp/32 + q) · 512` holds, at `r · 32 + c · 2 + p`, the value at row
        // `q · 32 + 2r + p` and column `j · 16 + c`.
        let b = Operand {
            values: b,
            outer: n,
            k,
            outer_major: trans_b,
        };
        pack(
            b,
            (np, kp),
            [b_tile_columns, b_tile_rows],
            &mut s.b_hi,
            &mut s.b_lo,
        );
        let operands = Packed {
            a_hi: &s.a_hi,
            a_lo: &s.a_lo,
            b_hi: &s.b_hi,
            b_lo: &s.b_lo,
            kq: kp / KBLOCK,
        };
        // SAFETY: the tile units are available (asserted); the operands hold the tiles of
        // `(mp, kp, np)` as packed just above, and `c` holds `m × n` values.
        unsafe { multiply_packed(&operands, (m, n), accumulate, c) };
    });
}

/// Grows `buffer` to `len` values without clearing it: every packed tile is written whole.
fn ensure_len(buffer: &mut Vec<u16>, len: usize) {
    if buffer.len() < len {
        buffer.resize(len, 0);
    }
}

/// One operand as stored: `outer × k` values (the rows of `op(A)`, the columns of `op(B)`),
/// laid out with `outer` or with `k` as the slower index.
struct Operand<'a> {
    values: &'a [f32],
    outer: usize,
    k: usize,
    outer_major: bool,
}

/// The tile writers for an operand stored outer-major and k-major: each packs one tile from
/// its source (rows `stride` apart) into `hi` and `lo`.
type TileWriters = [unsafe fn(&[f32], usize, &mut [u16], &mut [u16]); 2];

/// Packs `operand` into `outer_padded / 16 × k_padded / 32` tiles, tile `(block, q)` at
/// `(block · kq + q) · 512` of `hi` and `lo`. A tile cut by the matrix's edges is copied into
/// a zero-padded block first.
fn pack(
    operand: Operand<'_>,
    (outer_padded, k_padded): (usize, usize),
    [outer_major_writer, k_major_writer]: TileWriters,
    hi: &mut Vec<u16>,
    lo: &mut Vec<u16>,
) {
    let Operand {
        values,
        outer,
        k,
        outer_major,
    } = operand;
    let (blocks, kq) = (outer_padded / TILE, k_padded / KBLOCK);
    ensure_len(hi, blocks * kq * TILE_LEN);
    ensure_len(lo, blocks * kq * TILE_LEN);
    let write = if outer_major {
        outer_major_writer
    } else {
        k_major_writer
    };
    let mut padded = [0.0f32; KBLOCK * KBLOCK];
    for block in 0..blocks {
        for q in 0..kq {
            let tile = (block * kq + q) * TILE_LEN;
            let (hi, lo) = (
                &mut hi[tile..tile + TILE_LEN],
                &mut lo[tile..tile + TILE_LEN],
            );
            let (o0, l0) = (block * TILE, q * KBLOCK);
            let whole = o0 + TILE <= outer && l0 + KBLOCK <= k;
            let (src, stride) = match (whole, outer_major) {
                (true, true) => (&values[o0 * k + l0..], k),
                (true, false) => (&values[l0 * outer + o0..], outer),
                (false, true) => {
                    let block = edge_block(values, k, (o0, l0), (outer, k), &mut padded);
                    (block, KBLOCK)
                }
                (false, false) => {
                    let block = edge_block(values, outer, (l0, o0), (k, outer), &mut padded);
                    (block, KBLOCK)
                }
            };
            // SAFETY: the tile's source lies inside `src` (whole tiles: checked by `whole`;
            // others: the padded block); AVX-512 comes with AMX.
            unsafe { write(src, stride, hi, lo) };
        }
    }
}

/// The block of `rows × cols` row-major `src` (rows `stride` apart) at `(r0, c0)`, up to 32
/// × 32, into `padded` with zeros beyond the matrix's edges; returns `padded`.
fn edge_block<'a>(
    src: &[f32],
    stride: usize,
    (r0, c0): (usize, usize),
    (rows, cols): (usize, usize),
    padded: &'a mut [f32; KBLOCK * KBLOCK],
) -> &'a [f32] {
    padded.fill(0.0);
    let width = (cols - c0.min(cols)).min(KBLOCK);
    let height = if width == 0 {
        0
    } else {
        (rows - r0.min(rows)).min(KBLOCK)
    };
    for r in 0..height {
        let from = (r0 + r) * stride + c0;
        padded[r * KBLOCK..r * KBLOCK + width].copy_from_slice(&src[from..from + width]);
    }
    padded
}

/// Both parts of 16 values, each in the low half of a 32-bit lane.
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn split_lanes(x: __m512) -> (__m512i, __m512i) {
    let round = |bits: __m512i| {
        let odd = _mm512_and_si512(_mm512_srli_epi32::<16>(bits), _mm512_set1_epi32(1));
        let biased = _mm512_add_epi32(bits, _mm512_add_epi32(odd, _mm512_set1_epi32(0x7fff)));
        _mm512_srli_epi32::<16>(biased)
    };
    let hi = round(_mm512_castps_si512(x));
    let rest = _mm512_sub_ps(x, _mm512_castsi512_ps(_mm512_slli_epi32::<16>(hi)));
    (hi, round(_mm512_castps_si512(rest)))
}

/// Two lanes' low halves as one 32-bit word: `a` in the low, `b` in the high half.
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn pair(a: __m512i, b: __m512i) -> __m512i {
    _mm512_or_si512(a, _mm512_slli_epi32::<16>(b))
}

/// Word offsets `r · 16` of the tile rows `r = 0..16`, for scattering one word per row.
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn row_words() -> __m512i {
    _mm512_set_epi32(
        240, 224, 208, 192, 176, 160, 144, 128, 112, 96, 80, 64, 48, 32, 16, 0,
    )
}

/// An A tile from 16 rows of 32 consecutive values, `stride` apart.
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn a_tile_rows(src: &[f32], stride: usize, hi: &mut [u16], lo: &mut [u16]) {
    assert!(src.len() >= (TILE - 1) * stride + KBLOCK && hi.len() >= TILE_LEN);
    for r in 0..TILE {
        for half in 0..2 {
            let (h, l) = split_lanes(_mm512_loadu_ps(src.as_ptr().add(r * stride + half * 16)));
            let out = r * KBLOCK + half * 16;
            _mm256_storeu_si256(hi.as_mut_ptr().add(out).cast(), _mm512_cvtepi32_epi16(h));
            _mm256_storeu_si256(lo.as_mut_ptr().add(out).cast(), _mm512_cvtepi32_epi16(l));
        }
    }
}

/// An A tile from 32 rows of 16 consecutive values, `stride` apart (`op(A)` transposed):
/// columns `c` and `c + 1` of the tile join into one 32-bit word per tile row, scattered.
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn a_tile_columns(src: &[f32], stride: usize, hi: &mut [u16], lo: &mut [u16]) {
    assert!(src.len() >= (KBLOCK - 1) * stride + TILE && hi.len() >= TILE_LEN);
    for c in (0..KBLOCK).step_by(2) {
        let (h0, l0) = split_lanes(_mm512_loadu_ps(src.as_ptr().add(c * stride)));
        let (h1, l1) = split_lanes(_mm512_loadu_ps(src.as_ptr().add((c + 1) * stride)));
        let at = _mm512_add_epi32(row_words(), _mm512_set1_epi32((c / 2) as i32));
        _mm512_i32scatter_epi32::<4>(hi.as_mut_ptr().cast(), at, pair(h0, h1));
        _mm512_i32scatter_epi32::<4>(lo.as_mut_ptr().cast(), at, pair(l0, l1));
    }
}

/// A B tile from 32 rows of 16 consecutive values, `stride` apart: rows `2r` and `2r + 1`
/// interleave into tile row `r`.
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn b_tile_rows(src: &[f32], stride: usize, hi: &mut [u16], lo: &mut [u16]) {
    assert!(src.len() >= (KBLOCK - 1) * stride + TILE && hi.len() >= TILE_LEN);
    for r in 0..TILE {
        let (h0, l0) = split_lanes(_mm512_loadu_ps(src.as_ptr().add(2 * r * stride)));
        let (h1, l1) = split_lanes(_mm512_loadu_ps(src.as_ptr().add((2 * r + 1) * stride)));
        _mm512_storeu_si512(hi.as_mut_ptr().add(r * KBLOCK).cast(), pair(h0, h1));
        _mm512_storeu_si512(lo.as_mut_ptr().add(r * KBLOCK).cast(), pair(l0, l1));
    }
}

/// A B tile from 16 rows of 32 consecutive values, `stride` apart (`op(B)` transposed): each
/// source row is one tile column, its pairs already adjacent, scattered one word per tile row.
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn b_tile_columns(src: &[f32], stride: usize, hi: &mut [u16], lo: &mut [u16]) {
    assert!(src.len() >= (TILE - 1) * stride + KBLOCK && hi.len() >= TILE_LEN);
    // Lanes 0..16 of a split are k = 0..16: narrowed to u16 and read as words, they are the
    // pairs of tile rows 0..8; the next 16 values give rows 8..16.
    let words = |a: __m512i, b: __m512i| {
        let (a, b) = (_mm512_cvtepi32_epi16(a), _mm512_cvtepi32_epi16(b));
        _mm512_inserti64x4::<1>(_mm512_castsi256_si512(a), b)
    };
    for c in 0..TILE {
        let row = src.as_ptr().add(c * stride);
        let (h0, l0) = split_lanes(_mm512_loadu_ps(row));
        let (h1, l1) = split_lanes(_mm512_loadu_ps(row.add(16)));
        let at = _mm512_add_epi32(row_words(), _mm512_set1_epi32(c as i32));
        _mm512_i32scatter_epi32::<4>(hi.as_mut_ptr().cast(), at, words(h0, h1));
        _mm512_i32scatter_epi32::<4>(lo.as_mut_ptr().cast(), at, words(l0, l1));
    }
}

/// Both operands, packed, and what the kernel needs to walk them.
struct Packed<'a> {
    a_hi: &'a [u16],
    a_lo: &'a [u16],
    b_hi: &'a [u16],
    b_lo: &'a [u16],
    /// `k` blocks of 32 per tile row or column block.
    kq: usize,
}

/// The tile configuration: palette 1, eight tiles of 16 rows × 64 bytes.
#[repr(C, align(64))]
struct TileConfig([u8; 64]);

impl TileConfig {
    fn sixteen_by_sixty_four() -> Self {
        let mut bytes = [0u8; 64];
        bytes[0] = 1;
        for tile in 0..8 {
            bytes[16 + 2 * tile] = 64; // bytes per row (little-endian u16)
            bytes[48 + tile] = TILE as u8; // rows
        }
        TileConfig(bytes)
    }
}

/// `C ← A·B (+ C)` over packed operands, `C` row-major `m × n`, in 32 × 32 blocks held in
/// `tmm0..tmm3`. Whole blocks are loaded from and stored to `C` in place; blocks cut by its
/// edges go through a zero-padded copy.
///
/// # Safety
/// The tile units must be [`available`], and the operands packed for `m`, `n` as [`gemm`]
/// packs them.
unsafe fn multiply_packed(p: &Packed<'_>, (m, n): (usize, usize), accumulate: bool, c: &mut [f32]) {
    const BLOCK: usize = 2 * TILE;
    let (mp, np) = (m.next_multiple_of(BLOCK), n.next_multiple_of(BLOCK));
    // The values of one panel: the `kq` tiles of a 16-row (A) or 16-column (B) block.
    let panel_len = p.kq * TILE_LEN;
    assert!(p.a_hi.len() >= mp / TILE * panel_len && p.b_hi.len() >= np / TILE * panel_len);
    assert!(p.a_lo.len() >= mp / TILE * panel_len && p.b_lo.len() >= np / TILE * panel_len);
    assert!(c.len() >= m * n);
    let config = TileConfig::sixteen_by_sixty_four();
    asm!("ldtilecfg [{}]", in(reg) config.0.as_ptr(), options(nostack, readonly));
    // A block of C has the size of a padded source block, so `edge_block` fills both.
    const _: () = assert!(BLOCK == KBLOCK);
    let mut edge = [0.0f32; KBLOCK * KBLOCK];
    for mb in (0..mp).step_by(BLOCK) {
        for nb in (0..np).step_by(BLOCK) {
            let (rows, cols) = ((m - mb).min(BLOCK), (n - nb).min(BLOCK));
            let whole = rows == BLOCK && cols == BLOCK;
            let (out, stride) = if whole {
                (c.as_mut_ptr().add(mb * n + nb), n)
            } else {
                if accumulate {
                    edge_block(c, n, (mb, nb), (m, n), &mut edge);
                } else {
                    edge.fill(0.0);
                }
                (edge.as_mut_ptr(), BLOCK)
            };
            let c_tiles = [
                out,
                out.add(TILE),
                out.add(TILE * stride),
                out.add(TILE * stride + TILE),
            ];
            if accumulate || !whole {
                load_accumulators(c_tiles, stride * 4);
            } else {
                asm!(
                    "tilezero tmm0",
                    "tilezero tmm1",
                    "tilezero tmm2",
                    "tilezero tmm3",
                    options(nostack, nomem)
                );
            }
            let panel = |part: &[u16], block: usize| part.as_ptr().add(block / TILE * panel_len);
            let hi = [
                panel(p.a_hi, mb),
                panel(p.a_hi, mb + TILE),
                panel(p.b_hi, nb),
                panel(p.b_hi, nb + TILE),
            ];
            let lo = [
                panel(p.a_lo, mb),
                panel(p.a_lo, mb + TILE),
                panel(p.b_lo, nb),
                panel(p.b_lo, nb + TILE),
            ];
            accumulate_split(hi, lo, p.kq);
            store_accumulators(c_tiles, stride * 4);
            if !whole {
                for r in 0..rows {
                    let to = (mb + r) * n + nb;
                    c[to..to + cols].copy_from_slice(&edge[r * BLOCK..r * BLOCK + cols]);
                }
            }
        }
    }
    asm!("tilerelease", options(nostack, nomem));
}

/// `tmm0..tmm3` from the four 16 × 16 blocks of `C` at `at`, rows `stride` bytes apart.
#[inline(always)]
unsafe fn load_accumulators(at: [*mut f32; 4], stride: usize) {
    asm!(
        "tileloadd tmm0, [{c0} + {s}*1]",
        "tileloadd tmm1, [{c1} + {s}*1]",
        "tileloadd tmm2, [{c2} + {s}*1]",
        "tileloadd tmm3, [{c3} + {s}*1]",
        c0 = in(reg) at[0],
        c1 = in(reg) at[1],
        c2 = in(reg) at[2],
        c3 = in(reg) at[3],
        s = in(reg) stride,
        options(nostack, readonly)
    );
}

/// `tmm0..tmm3` into the four 16 × 16 blocks of `C` at `at`, rows `stride` bytes apart.
#[inline(always)]
unsafe fn store_accumulators(at: [*mut f32; 4], stride: usize) {
    asm!(
        "tilestored [{c0} + {s}*1], tmm0",
        "tilestored [{c1} + {s}*1], tmm1",
        "tilestored [{c2} + {s}*1], tmm2",
        "tilestored [{c3} + {s}*1], tmm3",
        c0 = in(reg) at[0],
        c1 = in(reg) at[1],
        c2 = in(reg) at[2],
        c3 = in(reg) at[3],
        s = in(reg) stride,
        options(nostack)
    );
}

/// `tmm0 += A0·B0`, `tmm1 += A0·B1`, `tmm2 += A1·B0`, `tmm3 += A1·B1` over `kq` consecutive
/// packed tiles from each of `[A0, A1, B0, B1]`, each product taken as `hi·hi + hi·lo + lo·hi`
/// while the `k` block's tiles are loaded: ten tile loads for twelve products. A tile load
/// costs about as much as two tile products here (36 against 14–16 cycles, measured with the
/// data in L1), so the loads, not the products, set the pace.
///
/// # Safety
/// Each pointer must start `kq` packed tiles; the tile configuration must be loaded.
#[inline(always)]
unsafe fn accumulate_split(hi: [*const u16; 4], lo: [*const u16; 4], kq: usize) {
    if kq == 0 {
        return;
    }
    asm!(
        "2:",
        "tileloadd tmm4, [{a0} + {s}*1]",
        "tileloadd tmm5, [{a1} + {s}*1]",
        "tileloadd tmm6, [{b0} + {s}*1]",
        "tileloadd tmm7, [{b1} + {s}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "tdpbf16ps tmm1, tmm4, tmm7",
        "tdpbf16ps tmm2, tmm5, tmm6",
        "tdpbf16ps tmm3, tmm5, tmm7",
        "tileloadd tmm6, [{b0l} + {s}*1]",
        "tileloadd tmm7, [{b1l} + {s}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "tdpbf16ps tmm1, tmm4, tmm7",
        "tdpbf16ps tmm2, tmm5, tmm6",
        "tdpbf16ps tmm3, tmm5, tmm7",
        "tileloadd tmm4, [{a0l} + {s}*1]",
        "tileloadd tmm5, [{a1l} + {s}*1]",
        "tileloadd tmm6, [{b0} + {s}*1]",
        "tileloadd tmm7, [{b1} + {s}*1]",
        "tdpbf16ps tmm0, tmm4, tmm6",
        "tdpbf16ps tmm1, tmm4, tmm7",
        "tdpbf16ps tmm2, tmm5, tmm6",
        "tdpbf16ps tmm3, tmm5, tmm7",
        "add {a0}, 1024",
        "add {a1}, 1024",
        "add {b0}, 1024",
        "add {b1}, 1024",
        "add {a0l}, 1024",
        "add {a1l}, 1024",
        "add {b0l}, 1024",
        "add {b1l}, 1024",
        "dec {n}",
        "jnz 2b",
        a0 = inout(reg) hi[0] => _,
        a1 = inout(reg) hi[1] => _,
        b0 = inout(reg) hi[2] => _,
        b1 = inout(reg) hi[3] => _,
        a0l = inout(reg) lo[0] => _,
        a1l = inout(reg) lo[1] => _,
        b0l = inout(reg) lo[2] => _,
        b1l = inout(reg) lo[3] => _,
        n = inout(reg) kq => _,
        s = in(reg) 64usize,
        options(nostack, readonly)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(
        ta: bool,
        tb: bool,
        m: usize,
        k: usize,
        n: usize,
        a: &[f32],
        b: &[f32],
    ) -> Vec<(f32, f32)> {
        let at = |i: usize, l: usize| if ta { a[l * m + i] } else { a[i * k + l] };
        let bt = |l: usize, j: usize| if tb { b[j * k + l] } else { b[l * n + j] };
        let mut c = vec![(0.0f32, 0.0f32); m * n];
        for i in 0..m {
            for j in 0..n {
                let products = (0..k).map(|l| at(i, l) as f64 * bt(l, j) as f64);
                let sum: f64 = products.clone().sum();
                let magnitude: f64 = products.map(f64::abs).sum();
                c[i * n + j] = (sum as f32, magnitude as f32);
            }
        }
        c
    }

    #[test]
    fn tile_products_match_f32_to_its_own_accuracy() {
        if !available() {
            return;
        }
        for (m, k, n) in [(3, 5, 4), (40, 70, 33), (64, 512, 96), (17, 200, 256)] {
            let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
            let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.71).cos()).collect();
            for ta in [false, true] {
                for tb in [false, true] {
                    for accumulate in [false, true] {
                        let mut c = vec![1.0; m * n];
                        gemm(ta, tb, (m, k, n), &a, &b, accumulate, &mut c);
                        let beta = if accumulate { 1.0 } else { 0.0 };
                        let want = naive(ta, tb, m, k, n, &a, &b);
                        // Two 8-bit parts carry 16 bits: errors of 2⁻¹⁶ of the terms' sizes.
                        for (got, &(want, magnitude)) in c.iter().zip(&want) {
                            let want = want + beta;
                            let tolerance = 4.0 * magnitude * 2f32.powi(-16) + 1e-5;
                            assert!(
                                (got - want).abs() < tolerance,
                                "{m}×{k}×{n} {ta} {tb}: {got} against {want}"
                            );
                        }
                    }
                }
            }
        }
    }
}
