//! The sparse occupancy map (`VoxelMap`): hashed blocks of 16³ voxels, one byte per voxel,
//! scan integration by DDA, and the box, sweep and gain-ray queries of the expert.

use std::collections::{HashMap, HashSet};

use glam::{IVec3, Vec3};
use serde::{Deserialize, Serialize};

use crate::config::{Integration, MapConfig, MapError};
use crate::dense::{DenseGrid, RayGrid};
use crate::hash::FastHasherBuilder;
use voxel::{Dda, FAN_WIDTH, Fan, LANES, Lanes};

/// Voxels along each edge of a block.
pub const BLOCK_VOXELS: i32 = 16;
const BLOCK_SHIFT: i32 = 4;
const BLOCK_MASK: i32 = BLOCK_VOXELS - 1;
const BLOCK_LEN: usize = (BLOCK_VOXELS * BLOCK_VOXELS * BLOCK_VOXELS) as usize;

/// Stored voxel codes. Two occupied codes: a hit voxel (`OCC_HIT`) has had its neighbourhood
/// dilated already, so the many returns of a scan that land in one voxel dilate it once.
pub(crate) const UNKNOWN: u8 = 0;
pub(crate) const FREE: u8 = 1;
pub(crate) const OCC_MARGIN: u8 = 2;
pub(crate) const OCC_HIT: u8 = 3;

/// The six face neighbours of a voxel, as index offsets.
pub const FACE_NEIGHBOURS: [IVec3; 6] = [
    IVec3::X,
    IVec3::NEG_X,
    IVec3::Y,
    IVec3::NEG_Y,
    IVec3::Z,
    IVec3::NEG_Z,
];

/// One block: voxel `(x, y, z)` (local, 0..16) at `x + 16 y + 256 z`.
pub(crate) type Block = [u8; BLOCK_LEN];

/// The state of one voxel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum VoxelState {
    /// Never observed.
    Unknown,
    /// A ray passed through it and no return landed in or near it.
    Free,
    /// A return landed in it or within `occupied_margin_voxels` of it.
    Occupied,
}

impl VoxelState {
    #[inline]
    pub(crate) fn from_code(code: u8) -> Self {
        match code {
            UNKNOWN => VoxelState::Unknown,
            FREE => VoxelState::Free,
            _ => VoxelState::Occupied,
        }
    }
}

/// The region a gain ray may count: world `(min, max)` corners [m], or `None` for no bound.
pub type RayBounds = Option<(Vec3, Vec3)>;

/// What a gain ray saw (see [`VoxelMap::ray_counts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RayCounts {
    /// Unknown voxels visited before the walk ended.
    pub unknown: u32,
    /// Free voxels visited before the walk ended.
    pub free: u32,
    /// The walk ended at an occupied voxel.
    pub hit_occupied: bool,
}

/// Block key and index within the block of voxel `v`.
#[inline]
pub(crate) fn split(v: IVec3) -> (IVec3, usize) {
    (v >> BLOCK_SHIFT, local_index(v & BLOCK_MASK))
}

#[inline]
fn local_index(l: IVec3) -> usize {
    (l.x | (l.y << BLOCK_SHIFT) | (l.z << (2 * BLOCK_SHIFT))) as usize
}

#[inline]
pub(crate) fn voxel_of(p: Vec3, voxel_m: f32) -> IVec3 {
    voxel::floor_to_voxel(p / voxel_m)
}

/// Scans with fewer points than this are integrated on one thread by
/// [`VoxelMap::integrate_parallel`] (below it, the second thread costs more than it saves).
pub const PARALLEL_MIN_POINTS: usize = 4096;

/// `dst = max(dst, src)` voxel by voxel; the (free, occupied) counts of `dst` before and after.
fn merge_block(dst: &mut Block, src: &Block) -> ((u64, u64), (u64, u64)) {
    let (mut free_was, mut occ_was, mut free_now, mut occ_now) = (0u32, 0u32, 0u32, 0u32);
    for (d, &s) in dst.iter_mut().zip(src.iter()) {
        let old = *d;
        let new = old.max(s);
        free_was += u32::from(old == FREE);
        occ_was += u32::from(old >= OCC_MARGIN);
        free_now += u32::from(new == FREE);
        occ_now += u32::from(new >= OCC_MARGIN);
        *d = new;
    }
    (
        (u64::from(free_was), u64::from(occ_was)),
        (u64::from(free_now), u64::from(occ_now)),
    )
}

fn new_block() -> Box<Block> {
    Box::new([UNKNOWN; BLOCK_LEN])
}

/// Writes occupied code `code` into `cell` unless it is already occupied (a hit upgrades a
/// margin voxel), keeping the counts.
#[inline]
fn occupy(cell: &mut u8, code: u8, free: &mut u64, occupied: &mut u64) {
    let old = *cell;
    if old < OCC_MARGIN {
        if old == FREE {
            *free -= 1;
        }
        *occupied += 1;
        *cell = code;
    } else if code == OCC_HIT {
        *cell = OCC_HIT;
    }
}

/// Reads voxel codes, remembering the last block looked up (rays and boxes stay in a block
/// for many voxels).
pub(crate) struct Cursor<'a> {
    map: &'a VoxelMap,
    key: IVec3,
    block: Option<&'a Block>,
}

impl<'a> Cursor<'a> {
    fn new(map: &'a VoxelMap) -> Self {
        Cursor {
            map,
            key: IVec3::MAX,
            block: map.block(IVec3::MAX),
        }
    }

    #[inline]
    pub(crate) fn code(&mut self, v: IVec3) -> u8 {
        let (key, i) = split(v);
        if key != self.key {
            self.key = key;
            self.block = self.map.block(key);
        }
        self.block.map_or(UNKNOWN, |b| b[i])
    }
}

/// The points at which [`VoxelMap::segment_free`] and [`DenseGrid::segment_free`] check the
/// box: `a`, `b`, and evenly spaced points between them at most half a voxel apart.
pub(crate) fn sweep_points(a: Vec3, b: Vec3, voxel_m: f32) -> impl Iterator<Item = Vec3> {
    let n = ((b - a).length() / (0.5 * voxel_m)).ceil();
    // A non-finite or absurd length gives one check at each end (box_free rejects NaN).
    let n = if n.is_finite() && n <= 1e7 {
        (n as u32).max(1)
    } else {
        1
    };
    (0..=n).map(move |i| a.lerp(b, i as f32 / n as f32))
}

/// The gain-ray walk shared by the map and the dense grid; `code` reads a voxel.
pub(crate) fn walk_ray(
    origin: Vec3,
    dir: Vec3,
    max_m: f32,
    bounds: RayBounds,
    voxel_m: f32,
    code: impl FnMut(IVec3) -> u8,
) -> RayCounts {
    match ray_walk(origin, dir, max_m, bounds, voxel_m) {
        Some((walk, lo, hi)) => count_walk(walk, lo, hi, code),
        None => RayCounts::default(),
    }
}

/// A gain ray's walk and its bounds as voxels `[lo, hi]` (none: the unbounded lattice), or
/// `None` for a ray that counts nothing (a non-finite origin, bound or length).
pub(crate) fn ray_walk(
    origin: Vec3,
    dir: Vec3,
    max_m: f32,
    bounds: RayBounds,
    voxel_m: f32,
) -> Option<(Dda, IVec3, IVec3)> {
    if !(origin.is_finite() && max_m >= 0.0 && max_m.is_finite()) {
        return None;
    }
    let (lo, hi) = match bounds {
        Some((a, b)) if a.is_finite() && b.is_finite() => {
            (voxel_of(a, voxel_m), voxel_of(b, voxel_m))
        }
        Some(_) => return None,
        None => (IVec3::MIN, IVec3::MAX),
    };
    let dir = dir.normalize_or_zero();
    Some((Dda::new(origin, origin + dir * max_m, voxel_m), lo, hi))
}

/// Counts the voxels of `walk` up to its first voxel outside `[lo, hi]` or its first
/// occupied voxel (`code` reads a voxel).
pub(crate) fn count_walk(
    walk: Dda,
    lo: IVec3,
    hi: IVec3,
    mut code: impl FnMut(IVec3) -> u8,
) -> RayCounts {
    let mut counts = RayCounts::default();
    for v in walk {
        if !(v.cmpge(lo).all() && v.cmple(hi).all()) {
            break;
        }
        match code(v) {
            UNKNOWN => counts.unknown += 1,
            FREE => counts.free += 1,
            _ => {
                counts.hit_occupied = true;
                break;
            }
        }
    }
    counts
}

/// Where the blocks an integration touched are: a direct-mapped table of 64 block keys and
/// their arena places (every ray of a scan starts in the same block, and neighbouring rays
/// walk the same ones), in front of the hash map.
struct BlockCache {
    slots: [(IVec3, u32); 64],
}

impl Default for BlockCache {
    fn default() -> Self {
        // IVec3::MAX is no block a finite walk reaches (voxel indices are i32).
        BlockCache {
            slots: [(IVec3::MAX, 0); 64],
        }
    }
}

impl BlockCache {
    /// The arena place of block `key` of `map`, created if new.
    #[inline]
    fn index(&mut self, map: &mut VoxelMap, key: IVec3) -> u32 {
        let h = (key.x as u32).wrapping_mul(0x9E37_79B1)
            ^ (key.y as u32).wrapping_mul(0x85EB_CA77)
            ^ (key.z as u32).wrapping_mul(0xC2B2_AE3D);
        let slot = &mut self.slots[(h >> 26) as usize];
        if slot.0 != key {
            *slot = (key, map.block_index(key));
        }
        slot.1
    }
}

/// The occupancy map: a hash map from block index to a block of 16³ one-byte voxels (held in an
/// arena, so an integration can remember where the blocks it touches are).
///
/// Voxel `v` covers `[v * voxel_m, (v + 1) * voxel_m)` per axis; block `k` holds voxels
/// `16 k .. 16 k + 16`. Blocks are created by integration only, so the memory grows with the
/// observed volume (4 KiB per block of 3.2³ m at 0.2 m voxels).
#[derive(Debug, Clone)]
pub struct VoxelMap {
    cfg: MapConfig,
    /// Block index → its place in `arena`.
    blocks: HashMap<IVec3, u32, FastHasherBuilder>,
    /// The blocks, in the order they were created.
    arena: Vec<Box<Block>>,
    free: u64,
    occupied: u64,
    /// The map the second half of a scan goes into when integrated on two threads (empty
    /// between integrations; see [`VoxelMap::integrate_parallel`]).
    half: Option<Box<VoxelMap>>,
    /// Blocks of a cleared map kept for reuse, all unknown.
    spare: Vec<Box<Block>>,
    /// The per-scan sets of [`Integration::Fast`] (empty between integrations).
    fast: FastSets,
}

/// The cell of [`Integration::Fast`]'s start lattice that point `p` is in, with its kind
/// (`hit`): its voxel, and which of the cells `1 / k` of a voxel a side (the last ones cut
/// short for a fractional `k`) it is in within that voxel. Cells are taken within voxels, so a
/// point skipped for its cell is in the voxel of the point that took the cell, whatever the
/// rounding: the same hit voxel.
fn start_cell(p: Vec3, voxel_m: f32, k: f32, hit: bool) -> (IVec3, u16) {
    let u = p / voxel_m;
    let v = voxel::floor_to_voxel(u);
    // In [0, ceil(k) - 1] <= 15 per axis (four bits each), whatever rounding gave (the
    // offset is at least 0 but for rounding, so truncation floors it).
    let top = k.ceil() as i32 - 1;
    let sub = ((u - v.as_vec3()) * k)
        .as_ivec3()
        .clamp(IVec3::ZERO, IVec3::splat(top));
    let bits = sub.x as u16 | (sub.y as u16) << 4 | (sub.z as u16) << 8 | u16::from(hit) << 12;
    (v, bits)
}

/// Where the ray of return `p` from `origin` is integrated to, and whether `p` is a hit:
/// `p` itself within `max_m`, else the point `max_m` along its direction (the ray then clears
/// its last voxel too); `None` for a non-finite `p`. Both integrations read points this way.
#[inline(always)]
fn ray_end(origin: Vec3, p: Vec3, max_m: f32) -> Option<(Vec3, bool)> {
    if !p.is_finite() {
        return None;
    }
    let delta = p - origin;
    let dist_m = delta.length();
    Some(if dist_m <= max_m {
        (p, true)
    } else {
        (origin + delta * (max_m / dist_m), false)
    })
}

/// A free ray's update of one voxel: unknown (0) becomes free (1), branch-free, counted in
/// `free`; other states are unchanged.
#[inline(always)]
fn free_if_unknown(cell: &mut u8, free: &mut u64) {
    let unknown = u8::from(*cell == UNKNOWN);
    *cell |= unknown;
    *free += u64::from(unknown);
}

/// The box the exact integration walks rays in lockstep in ([`Lanes`]): a dense index
/// around the sensor, 512 x 512 x 16384 voxels (x in bits 0-8 of a `u32`, y in 9-17, z in
/// 18-31), its corner on a block corner, so the index's bits name a voxel's block
/// ([`LANE_BLOCK_BITS`]) and its place in the block ([`lane_block`], [`lane_local`]).
const LANE_BOX: IVec3 = IVec3::new(512, 512, 16384);
/// Where y and z start in a lane index.
const LANE_Y_SHIFT: u32 = 9;
const LANE_Z_SHIFT: u32 = 18;
/// The bits of a lane index that name its block: x 4-8, y 13-17, z 22-31.
const LANE_BLOCK_BITS: u32 = 0x1f << BLOCK_SHIFT
    | 0x1f << (LANE_Y_SHIFT + BLOCK_SHIFT as u32)
    | u32::MAX << (LANE_Z_SHIFT + BLOCK_SHIFT as u32);
/// Rows of lane indices a lane walk writes at a time.
const LANE_ROWS: usize = 32;

/// The corner of the lane box around the sensor's voxel `sensor`: a block corner, the
/// sensor's voxel at least 240 voxels from each side along x and y; `None` for a sensor voxel
/// too near the ends of `i32`.
fn lane_box(sensor: IVec3) -> Option<IVec3> {
    let half = (LANE_BOX / 2).as_i64vec3();
    let corner = ((sensor.as_i64vec3() - half) >> BLOCK_SHIFT as i64) << BLOCK_SHIFT as i64;
    let far = corner + LANE_BOX.as_i64vec3();
    (corner.min_element() >= i64::from(i32::MIN) && far.max_element() <= i64::from(i32::MAX))
        .then(|| corner.as_ivec3())
}

/// The lane index of offset `d` from the lane box's corner (inside the box).
#[inline]
fn lane_index(d: IVec3) -> u32 {
    d.x as u32 | (d.y as u32) << LANE_Y_SHIFT | (d.z as u32) << LANE_Z_SHIFT
}

/// The block of lane index `idx`, as an offset from the corner's block.
#[inline(always)]
fn lane_block(idx: u32) -> IVec3 {
    let b = idx >> BLOCK_SHIFT;
    IVec3::new(
        (b & 0x1f) as i32,
        (b >> LANE_Y_SHIFT & 0x1f) as i32,
        (b >> LANE_Z_SHIFT) as i32,
    )
}

/// The place in its block ([`local_index`]) of the voxel of lane index `idx`.
#[inline(always)]
fn lane_local(idx: u32) -> usize {
    let mask = BLOCK_MASK as u32;
    (idx & mask
        | (idx >> LANE_Y_SHIFT & mask) << BLOCK_SHIFT
        | (idx >> LANE_Z_SHIFT & mask) << (2 * BLOCK_SHIFT)) as usize
}

/// Is voxel `v` inside the lane box with corner `corner`?
#[inline]
fn in_lane_box(v: IVec3, corner: IVec3) -> bool {
    let d = v.as_i64vec3() - corner.as_i64vec3();
    d.cmpge(glam::I64Vec3::ZERO).all() && d.cmplt(LANE_BOX.as_i64vec3()).all()
}

/// The per-move index strides of a lane walk with step `signs`.
fn lane_strides(signs: IVec3) -> [i64; 3] {
    [
        i64::from(signs.x),
        i64::from(signs.y) << LANE_Y_SHIFT,
        i64::from(signs.z) << LANE_Z_SHIFT,
    ]
}

/// Voxels a ray must have left (after its jump) to walk in lockstep; shorter walks go alone.
/// (Every ray in the box in lockstep, jumped there too, made gb on the mine 1.05x slower,
/// though the benches' tube scan ran faster: many of the mine's rays are short after the jump,
/// and a group waited on its longest jump.)
const LANE_MIN_VOXELS: u64 = 24;

/// The working set of the lockstep walks of one integration.
struct LaneWork {
    lanes: Lanes,
    rows: [[u32; LANES]; LANE_ROWS],
    /// The fan's rays that walk in lockstep: voxels left (top 24 bits), place in the fan.
    queue: Vec<u32>,
    /// By place in the fan: the queued rays' walks, jumped.
    walks: [Dda; FAN_WIDTH],
}

/// Words of a block's bit set (a bit per voxel).
const BLOCK_WORDS: usize = BLOCK_LEN / 64;

/// The sets a [`Integration::Fast`] integration keeps over one half scan: the voxels its rays
/// visited (a bit per voxel of each arena block touched, the touched blocks listed for the
/// reset), and the cells of the finer start lattice its points started in, with their kind.
#[derive(Debug, Clone, Default)]
struct FastSets {
    visited: Vec<[u64; BLOCK_WORDS]>,
    touched: Vec<bool>,
    touched_list: Vec<u32>,
    starts: HashSet<(IVec3, u16), FastHasherBuilder>,
}

impl FastSets {
    /// Makes room for arena block `at`'s bits and lists it for the reset: before
    /// [`Self::visit`] on its voxels.
    #[inline]
    fn enter(&mut self, at: u32) {
        let b = at as usize;
        if b >= self.visited.len() {
            self.visited.resize(b + 1, [0; BLOCK_WORDS]);
            self.touched.resize(b + 1, false);
        }
        if !self.touched[b] {
            self.touched[b] = true;
            self.touched_list.push(at);
        }
    }

    /// Marks voxel `i` of arena block `at` ([`Self::enter`]ed) visited; true if it was
    /// already.
    #[inline]
    fn visit(&mut self, at: u32, i: usize) -> bool {
        let word = &mut self.visited[at as usize][i / 64];
        let mask = 1u64 << (i % 64);
        let was = *word & mask != 0;
        *word |= mask;
        was
    }

    /// Empties both sets (only the blocks touched are wiped).
    fn reset(&mut self) {
        for at in self.touched_list.drain(..) {
            self.visited[at as usize] = [0; BLOCK_WORDS];
            self.touched[at as usize] = false;
        }
        self.starts.clear();
    }
}

impl VoxelMap {
    /// An empty map (every voxel unknown).
    pub fn new(cfg: MapConfig) -> Result<Self, MapError> {
        cfg.validate()?;
        Ok(Self::empty(cfg))
    }

    /// An empty map of an already validated configuration.
    fn empty(cfg: MapConfig) -> Self {
        VoxelMap {
            cfg,
            blocks: HashMap::with_hasher(FastHasherBuilder),
            arena: Vec::new(),
            free: 0,
            occupied: 0,
            half: None,
            spare: Vec::new(),
            fast: FastSets::default(),
        }
    }

    /// The map's parameters.
    pub fn config(&self) -> &MapConfig {
        &self.cfg
    }

    /// Edge length of a voxel [m].
    pub fn voxel_m(&self) -> f32 {
        self.cfg.voxel_m
    }

    /// Forgets every observation (for a new episode); keeps the configuration.
    pub fn clear(&mut self) {
        self.blocks.clear();
        self.arena.clear();
        self.free = 0;
        self.occupied = 0;
    }

    /// [`Self::clear`], keeping the blocks (wiped) for reuse.
    fn recycle(&mut self) {
        for mut block in std::mem::take(&mut self.arena) {
            block.fill(UNKNOWN);
            self.spare.push(block);
        }
        self.clear();
    }

    /// The voxel containing world point `p` [m]: `floor(p / voxel_m)`.
    pub fn voxel_of(&self, p: Vec3) -> IVec3 {
        voxel_of(p, self.cfg.voxel_m)
    }

    /// The centre of voxel `v` in the world [m].
    pub fn center_of(&self, v: IVec3) -> Vec3 {
        (v.as_vec3() + Vec3::splat(0.5)) * self.cfg.voxel_m
    }

    /// The state of the voxel containing `p` [m].
    pub fn state(&self, p: Vec3) -> VoxelState {
        self.state_at(self.voxel_of(p))
    }

    /// The state of voxel `v`; unknown if never observed.
    pub fn state_at(&self, v: IVec3) -> VoxelState {
        VoxelState::from_code(self.code(v))
    }

    #[inline]
    fn code(&self, v: IVec3) -> u8 {
        let (key, i) = split(v);
        self.block(key).map_or(UNKNOWN, |b| b[i])
    }

    pub(crate) fn block(&self, key: IVec3) -> Option<&Block> {
        self.blocks.get(&key).map(|&i| &*self.arena[i as usize])
    }

    /// The place of block `key` in the arena, created (all unknown) if new.
    fn block_index(&mut self, key: IVec3) -> u32 {
        let (arena, spare) = (&mut self.arena, &mut self.spare);
        *self.blocks.entry(key).or_insert_with(|| {
            arena.push(spare.pop().unwrap_or_else(new_block));
            (arena.len() - 1) as u32
        })
    }

    /// Sets voxel `v` directly (synthetic maps and tests). Setting `Occupied` marks that voxel
    /// only, without the dilation a hit gets; any state may be overwritten here.
    pub fn set_state_at(&mut self, v: IVec3, state: VoxelState) {
        let (key, i) = split(v);
        let code = match state {
            VoxelState::Unknown => UNKNOWN,
            VoxelState::Free => FREE,
            VoxelState::Occupied => OCC_MARGIN,
        };
        if code == UNKNOWN && !self.blocks.contains_key(&key) {
            return;
        }
        let at = self.block_index(key);
        let cell = &mut self.arena[at as usize][i];
        let old = *cell;
        if VoxelState::from_code(old) == state {
            return;
        }
        match VoxelState::from_code(old) {
            VoxelState::Unknown => {}
            VoxelState::Free => self.free -= 1,
            VoxelState::Occupied => self.occupied -= 1,
        }
        match state {
            VoxelState::Unknown => {}
            VoxelState::Free => self.free += 1,
            VoxelState::Occupied => self.occupied += 1,
        }
        *cell = code;
    }

    /// Integrates one scan: the sensor `origin` and the returns `points_world`, both in the
    /// world frame [m].
    ///
    /// For a return within `max_ray_m` of the origin, every voxel the ray passes through from
    /// the origin's voxel up to (not including) the return's voxel becomes free, and the
    /// return's voxel and its `occupied_margin_voxels` neighbourhood become occupied. A return
    /// beyond `max_ray_m` only frees the voxels of the ray's first `max_ray_m` (its last voxel
    /// included). Occupied is sticky (noise-free simulation): a free ray never clears an
    /// occupied voxel, so the result does not depend on the order of rays or scans.
    /// Non-finite points (and a non-finite origin) are ignored.
    ///
    /// The rays whose walks stay in a box of 512 x 512 x 16384 voxels around the sensor (at
    /// least 240 voxels, 48 m at 0.2 m, along x and y) walk [`LANES`] at a time in lockstep
    /// ([`Lanes`]), the rest alone; the voxels are the same ([`Dda`]'s).
    ///
    /// That is [`Integration::Exact`], the default; [`Integration::Fast`] walks fewer voxels
    /// (see it), each half of the scan on its own.
    pub fn integrate(&mut self, origin: Vec3, points_world: &[Vec3]) {
        match self.cfg.integration {
            Integration::Exact => {
                let skip_m = self.known_start_m(origin, points_world);
                self.integrate_jumping(origin, points_world, skip_m);
            }
            Integration::Fast => {
                let (first, second) = points_world.split_at(points_world.len() / 2);
                self.integrate_fast(origin, first);
                self.integrate_fast(origin, second);
            }
        }
    }

    /// [`Integration::Fast`] of one half scan (see it): points in their order, each a ray
    /// walked from its return (or its end at `max_ray_m`) back towards `origin`.
    fn integrate_fast(&mut self, origin: Vec3, points_world: &[Vec3]) {
        if !origin.is_finite() {
            return;
        }
        let mut sets = std::mem::take(&mut self.fast);
        sets.reset();
        let max_m = self.cfg.max_ray_m;
        let k = self.cfg.fast_start_subsampling;
        let mut cache = BlockCache::default();
        for &p in points_world {
            let Some((end, hit)) = ray_end(origin, p, max_m) else {
                continue;
            };
            // A point whose start cell an earlier point of its kind took adds (almost)
            // nothing: its hit voxel is that point's.
            if !sets.starts.insert(start_cell(p, self.cfg.voxel_m, k, hit)) {
                continue;
            }
            self.fast_ray(end, origin, hit, &mut sets, &mut cache);
            if hit {
                self.mark_hit(self.voxel_of(p), &mut cache);
            }
        }
        sets.reset();
        self.fast = sets;
    }

    /// Frees the unknown voxels of `end → origin`, the first one excluded if `hit`, until
    /// more than `fast_max_consecutive_collisions` consecutive voxels were visited already.
    fn fast_ray(
        &mut self,
        end: Vec3,
        origin: Vec3,
        hit: bool,
        sets: &mut FastSets,
        cache: &mut BlockCache,
    ) {
        let limit = self.cfg.fast_max_consecutive_collisions;
        let mut collisions = 0u32;
        let mut first = true;
        // The block of the last voxel (rays stay in one for many voxels).
        let (mut key, mut at) = (IVec3::MAX, 0u32);
        for v in Dda::new(end, origin, self.cfg.voxel_m) {
            let (k, i) = split(v);
            if k != key {
                key = k;
                at = cache.index(self, k);
                sets.enter(at);
            }
            if sets.visit(at, i) {
                collisions += 1;
                if collisions > limit {
                    return;
                }
            } else {
                collisions = 0;
            }
            if !(first && hit) {
                free_if_unknown(&mut self.arena[at as usize][i], &mut self.free);
            }
            first = false;
        }
    }

    /// How far [m] every ray of the scan can jump through voxels this map already knows
    /// (free or occupied, which a free ray does not change): the stretch every walk of
    /// [`Self::integrate_jumping`] jumps ([`voxel::jump_start_m`]).
    fn known_start_m(&self, origin: Vec3, points_world: &[Vec3]) -> f32 {
        let mut cursor = Cursor::new(self);
        voxel::jump_start_m(origin, points_world, self.cfg.voxel_m, |v| {
            cursor.code(v) != UNKNOWN
        })
    }

    /// [`Self::integrate`], each ray's first `skip_m` [m] jumped (voxels known already).
    fn integrate_jumping(&mut self, origin: Vec3, points_world: &[Vec3], skip_m: f32) {
        self.integrate_jumping_by(origin, points_world, skip_m, true);
    }

    /// [`Self::integrate_jumping`], the rays inside the lane box walked in lockstep when
    /// `lanes` (else each alone: the walk the lanes must agree with, voxel for voxel).
    fn integrate_jumping_by(
        &mut self,
        origin: Vec3,
        points_world: &[Vec3],
        skip_m: f32,
        lanes: bool,
    ) {
        if !origin.is_finite() {
            return;
        }
        let max_m = self.cfg.max_ray_m;
        // Every walk starts in the sensor's voxel (the fan's first voxel).
        let corner = lane_box(voxel_of(origin, self.cfg.voxel_m)).filter(|_| lanes);
        let mut cache = BlockCache::default();
        // The rays go by fans (their walks set up together), in the points' order.
        let mut fan = Box::new(Fan::new());
        let mut work = Box::new(LaneWork {
            lanes: Lanes::new(),
            rows: [[0; LANES]; LANE_ROWS],
            queue: Vec::with_capacity(FAN_WIDTH),
            walks: std::array::from_fn(|_| Dda::new(Vec3::ZERO, Vec3::ZERO, 1.0)),
        });
        // Per ray of a fan: its end, and its return when that is a hit.
        let (mut ends, mut hits) = (Vec::with_capacity(FAN_WIDTH), Vec::with_capacity(FAN_WIDTH));
        for points in points_world.chunks(FAN_WIDTH) {
            ends.clear();
            hits.clear();
            for &p in points {
                if let Some((end, hit)) = ray_end(origin, p, max_m) {
                    ends.push(end);
                    hits.push(hit.then_some(p));
                }
            }
            fan.set(origin, &ends, self.cfg.voxel_m);
            // Every ray jumps its first skip_m (the fan's lanes together); those with more
            // than LANE_MIN_VOXELS voxels left inside the lane box then walk in lockstep, the
            // rest alone.
            fan.jump(skip_m);
            work.queue.clear();
            for (i, &hit) in hits.iter().enumerate() {
                let walk = fan.walk(i);
                if let Some(corner) = corner
                    && walk.len_left() > LANE_MIN_VOXELS
                    && in_lane_box(walk.end(), corner)
                {
                    work.queue
                        .push((walk.len_left().min(0xff_ffff) as u32) << 8 | i as u32);
                    work.walks[i] = walk;
                    continue;
                }
                self.clear_ray(walk, hit.is_some(), &mut cache);
                if corner.is_none()
                    && let Some(p) = hit
                {
                    // Without lanes, each hit right after its ray: the order the lanes'
                    // (below) must give the same map as.
                    self.mark_hit(self.voxel_of(p), &mut cache);
                }
            }
            if let Some(corner) = corner {
                self.clear_lanes(corner, &mut work, &mut cache);
                // After the fan's frees: a hit raises its voxel over free, so the lanes may
                // free a hit's own voxel (the walk alone leaves it out).
                for &p in hits.iter().flatten() {
                    self.mark_hit(self.voxel_of(p), &mut cache);
                }
            }
        }
    }

    /// Frees the unknown voxels of the queued walks (`work.queue`, `work.walks`: jumped
    /// already, inside the lane box with corner `corner`), [`LANES`] at a time in lockstep,
    /// longest first; a ray's last voxel is freed too (a hit's is marked after).
    fn clear_lanes(&mut self, corner: IVec3, work: &mut LaneWork, cache: &mut BlockCache) {
        let LaneWork {
            lanes,
            rows,
            queue,
            walks,
        } = work;
        queue.sort_unstable_by(|a, b| b.cmp(a));
        let corner_key = corner >> BLOCK_SHIFT;
        let mut freed = 0u64;
        for group in queue.chunks(LANES) {
            for (lane, &key) in group.iter().enumerate() {
                let walk = &walks[(key & 0xff) as usize];
                let index = lane_index(walk.voxel() - corner);
                let loaded = lanes.load(lane, walk, index, lane_strides(walk.step_signs()));
                debug_assert!(loaded, "a queued walk of more than u32::MAX moves");
                // The lane's voxels below: its moves and the one it is in.
                debug_assert_eq!(u64::from(lanes.left(lane)) + 1, walk.len_left());
            }
            for lane in group.len()..LANES {
                lanes.park(lane, 0);
            }
            // Voxels left per lane, the one it is in included (none for a spare lane).
            let voxels: [usize; LANES] = std::array::from_fn(|l| {
                if l < group.len() {
                    lanes.left(l) as usize + 1
                } else {
                    0
                }
            });
            let longest = voxels.iter().copied().max().unwrap_or(0);
            let mut done = 0;
            while done < longest {
                let n = (longest - done).min(LANE_ROWS);
                lanes.run(&mut rows[..n]);
                for (l, &count) in voxels.iter().enumerate().take(group.len()) {
                    let lane_rows = &rows[..count.saturating_sub(done).min(n)];
                    // The lane's voxels by block: a block's place is found once per stay.
                    let mut r = 0;
                    while r < lane_rows.len() {
                        let id = lane_rows[r][l] & LANE_BLOCK_BITS;
                        let at = cache.index(self, corner_key + lane_block(id));
                        let block: &mut Block = &mut self.arena[at as usize];
                        while let Some(row) = lane_rows.get(r)
                            && row[l] & LANE_BLOCK_BITS == id
                        {
                            let cell = &mut block[lane_local(row[l])];
                            // A branch here, not the walk alone's branch-free update: no walk
                            // branches beside it, and a place seen (most voxels known) skips
                            // the store (scan already mapped 5.9 against 6.6 ms).
                            if *cell == UNKNOWN {
                                *cell = FREE;
                                freed += 1;
                            }
                            r += 1;
                        }
                    }
                }
                done += n;
            }
        }
        self.free += freed;
    }

    /// [`Self::integrate`] on two threads (rayon): the second half of the points goes into a
    /// second map, merged into this one after. The map is the same, voxel for voxel and count
    /// for count: a voxel's final state is the highest of what its rays and hits made it
    /// (unknown < free < occupied margin < hit, occupied being sticky), whatever their order.
    /// This rests on the map's invariant that a hit voxel's neighbourhood is occupied (a hit
    /// dilates once, so the second map, which dilates afresh, adds nothing there); it holds
    /// for maps built by integration, and [`Self::set_state_at`], which may lower any voxel,
    /// can break it. With [`Integration::Fast`] each half keeps its own sets, as
    /// [`Self::integrate`] runs the halves one after the other, so the map is the same there
    /// too. Scans under [`PARALLEL_MIN_POINTS`] points are integrated on this thread, as is
    /// everything when rayon has a single thread.
    pub fn integrate_parallel(&mut self, origin: Vec3, points_world: &[Vec3]) {
        if points_world.len() < PARALLEL_MIN_POINTS || rayon::current_num_threads() < 2 {
            self.integrate(origin, points_world);
            return;
        }
        let mut half = self
            .half
            .take()
            .unwrap_or_else(|| Box::new(Self::empty(self.cfg.clone())));
        let (first, second) = points_world.split_at(points_world.len() / 2);
        match self.cfg.integration {
            Integration::Exact => {
                // Both halves jump what this map knows: the second map's voxels there are
                // raised to this map's (higher) states by the merge anyway.
                let skip_m = self.known_start_m(origin, points_world);
                rayon::join(
                    || self.integrate_jumping(origin, first, skip_m),
                    || half.integrate_jumping(origin, second, skip_m),
                );
            }
            // Each half on its own sets, as `integrate` does them one after the other.
            Integration::Fast => {
                rayon::join(
                    || self.integrate_fast(origin, first),
                    || half.integrate_fast(origin, second),
                );
            }
        }
        self.merge(&half);
        half.recycle();
        self.half = Some(half);
    }

    /// Raises every voxel to at least its state in `other`, keeping the counts.
    fn merge(&mut self, other: &VoxelMap) {
        // In the other map's hash order: nothing reads the arena's order.
        for (key, &from) in &other.blocks {
            let at = self.block_index(*key);
            let (was, now) = merge_block(&mut self.arena[at as usize], &other.arena[from as usize]);
            // Counts of (free, occupied) voxels in the block before and after.
            self.free = self.free + now.0 - was.0;
            self.occupied = self.occupied + now.1 - was.1;
        }
    }

    /// Frees the unknown voxels of a ray from the voxel its walk `walk` (its [`Dda`]) is in
    /// on (the walk has jumped the known voxels already: see [`Self::known_start_m`]), the
    /// last one excluded if `exclude_last`.
    ///
    /// The walk goes by moves ([`Dda::step`]): within a block the voxel's index moves by the
    /// axis's stride, and a count per axis of the moves left before the block's edge tells
    /// when a move leaves the block.
    fn clear_ray(&mut self, mut walk: Dda, exclude_last: bool, cache: &mut BlockCache) {
        let mut todo = walk.len_left().saturating_sub(u64::from(exclude_last));
        if todo == 0 {
            return;
        }
        let signs = walk.step_signs();
        // Per axis: the index stride, and how many moves are left before the walk leaves the
        // block, each axis in its own variables (arrays indexed by the moved axis live on the
        // stack, and every move then waited on a store's forwarding).
        let (dx, dy, dz) = (
            signs.x as isize,
            signs.y as isize * BLOCK_VOXELS as isize,
            signs.z as isize * (BLOCK_VOXELS * BLOCK_VOXELS) as isize,
        );
        // Moves along an axis of sign `s` from local coordinate `l` that stay in the block (an
        // axis that never moves has any).
        let room = |l: i32, s: i32| if s > 0 { BLOCK_MASK - l } else { l };
        // Voxels this ray frees, added to the map's count once.
        let mut freed = 0u64;
        loop {
            let v = walk.voxel();
            let at = cache.index(self, v >> BLOCK_SHIFT);
            let block: &mut Block = &mut self.arena[at as usize];
            let local = v & BLOCK_MASK;
            let mut i = local_index(local) as isize;
            let (mut rx, mut ry, mut rz) = (
                room(local.x, signs.x),
                room(local.y, signs.y),
                room(local.z, signs.z),
            );
            // Stay on this block while the ray is in it.
            loop {
                free_if_unknown(&mut block[i as usize], &mut freed);
                todo -= 1;
                if todo == 0 {
                    self.free += freed;
                    return;
                }
                match walk.step() {
                    Some(0) if rx > 0 => (rx, i) = (rx - 1, i + dx),
                    Some(1) if ry > 0 => (ry, i) = (ry - 1, i + dy),
                    Some(2) if rz > 0 => (rz, i) = (rz - 1, i + dz),
                    // Off the block's edge: the next block.
                    Some(_) => break,
                    None => {
                        self.free += freed;
                        return;
                    }
                }
            }
        }
    }

    /// Marks a hit voxel and, the first time, its neighbourhood occupied.
    // Inlined into both integrations: called from two, LLVM made it a call, and the exact
    // one lost 2-4% (alternated bench binaries).
    #[inline(always)]
    fn mark_hit(&mut self, v: IVec3, cache: &mut BlockCache) {
        let (key, i) = split(v);
        let m = self.cfg.occupied_margin_voxels as i32;
        let at = cache.index(self, key);
        let (free, occupied) = (&mut self.free, &mut self.occupied);
        let block = &mut self.arena[at as usize];
        if block[i] == OCC_HIT {
            return;
        }
        occupy(&mut block[i], OCC_HIT, free, occupied);
        if m == 0 {
            return;
        }
        let l = v & BLOCK_MASK;
        if l.cmpge(IVec3::splat(m)).all() && l.cmple(IVec3::splat(BLOCK_MASK - m)).all() {
            // The whole neighbourhood is inside this block.
            for dz in -m..=m {
                for dy in -m..=m {
                    for dx in -m..=m {
                        let j = local_index(l + IVec3::new(dx, dy, dz));
                        occupy(&mut block[j], OCC_MARGIN, free, occupied);
                    }
                }
            }
        } else {
            for dz in -m..=m {
                for dy in -m..=m {
                    for dx in -m..=m {
                        // A neighbour past the ends of the lattice does not exist.
                        let Some(n) = v.checked_add(IVec3::new(dx, dy, dz)) else {
                            continue;
                        };
                        let (key, j) = split(n);
                        let at = cache.index(self, key);
                        let block = &mut self.arena[at as usize];
                        occupy(
                            &mut block[j],
                            OCC_MARGIN,
                            &mut self.free,
                            &mut self.occupied,
                        );
                    }
                }
            }
        }
    }

    /// Number of allocated blocks.
    pub fn block_count(&self) -> usize {
        self.blocks.len()
    }

    /// Observed voxel counts: (free, occupied).
    pub fn counts(&self) -> (u64, u64) {
        (self.free, self.occupied)
    }

    /// Observed volume, free plus occupied [m³].
    pub fn observed_volume_m3(&self) -> f64 {
        (self.free + self.occupied) as f64 * f64::from(self.cfg.voxel_m).powi(3)
    }

    /// Every occupied voxel, sorted by (x, y, z) (for logs and comparisons).
    pub fn occupied_voxels(&self) -> Vec<IVec3> {
        let mut out = Vec::with_capacity(usize::try_from(self.occupied).unwrap_or(0));
        for (key, &at) in &self.blocks {
            let base = *key * BLOCK_VOXELS;
            for (i, &code) in self.arena[at as usize].iter().enumerate() {
                if code >= OCC_MARGIN {
                    let i = i as i32;
                    let l = IVec3::new(
                        i & BLOCK_MASK,
                        (i >> BLOCK_SHIFT) & BLOCK_MASK,
                        i >> (2 * BLOCK_SHIFT),
                    );
                    out.push(base + l);
                }
            }
        }
        out.sort_unstable_by_key(|v| v.to_array());
        out
    }

    /// Frontier voxels: free voxels with at least one unknown face neighbour (the boundary
    /// between mapped free space and the unobserved), sorted by (x, y, z).
    pub fn frontier_voxels(&self) -> Vec<IVec3> {
        let mut out = Vec::new();
        for (key, &at) in &self.blocks {
            let base = *key * BLOCK_VOXELS;
            let block = &self.arena[at as usize];
            for (i, &code) in block.iter().enumerate() {
                if code != FREE {
                    continue;
                }
                let i = i as i32;
                let l = IVec3::new(
                    i & BLOCK_MASK,
                    (i >> BLOCK_SHIFT) & BLOCK_MASK,
                    i >> (2 * BLOCK_SHIFT),
                );
                let unknown_face = FACE_NEIGHBOURS.iter().any(|f| {
                    let n = l + *f;
                    if n.cmpge(IVec3::ZERO).all() && n.cmplt(IVec3::splat(BLOCK_VOXELS)).all() {
                        block[local_index(n)] == UNKNOWN
                    } else {
                        self.code(base + n) == UNKNOWN
                    }
                });
                if unknown_face {
                    out.push(base + l);
                }
            }
        }
        out.sort_unstable_by_key(|v| v.to_array());
        out
    }

    /// The voxel index range `(min, max)` (inclusive) of the allocated blocks: every observed
    /// voxel lies inside it. `None` for an empty map.
    pub fn block_bounds(&self) -> Option<(IVec3, IVec3)> {
        let mut keys = self.blocks.keys();
        let first = *keys.next()?;
        let (lo, hi) = keys.fold((first, first), |(lo, hi), &k| (lo.min(k), hi.max(k)));
        Some((
            lo * BLOCK_VOXELS,
            hi * BLOCK_VOXELS + IVec3::splat(BLOCK_MASK),
        ))
    }

    /// Is the axis-aligned box `[center - half, center + half]` [m] free: is every voxel it
    /// touches free? Unknown and occupied voxels block; so does a non-finite box. A box face
    /// exactly on a voxel face counts as touching the voxel beyond it.
    pub fn box_free(&self, center: Vec3, half_extents: Vec3) -> bool {
        if !(center.is_finite() && half_extents.is_finite()) {
            return false;
        }
        let half = half_extents.abs();
        let lo = self.voxel_of(center - half);
        let hi = self.voxel_of(center + half);
        let (klo, khi) = (lo >> BLOCK_SHIFT, hi >> BLOCK_SHIFT);
        for kz in klo.z..=khi.z {
            for ky in klo.y..=khi.y {
                for kx in klo.x..=khi.x {
                    let key = IVec3::new(kx, ky, kz);
                    let Some(block) = self.block(key) else {
                        return false;
                    };
                    let base = key * BLOCK_VOXELS;
                    let a = (lo - base).max(IVec3::ZERO);
                    let b = (hi - base).min(IVec3::splat(BLOCK_MASK));
                    for z in a.z..=b.z {
                        for y in a.y..=b.y {
                            let row = local_index(IVec3::new(0, y, z));
                            let cells = &block[row + a.x as usize..=row + b.x as usize];
                            if cells.iter().any(|&c| c != FREE) {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    }

    /// Is the box of `half_extents` [m] swept from `a` to `b` free? Checked with
    /// [`VoxelMap::box_free`] at `a`, `b` and points between at most half a voxel apart, so a
    /// voxel the continuous sweep only grazes (by less than a quarter voxel, off the sample
    /// boxes) can be missed; inflate the box to be strict. Same discretisation as
    /// [`DenseGrid::segment_free`].
    pub fn segment_free(&self, a: Vec3, b: Vec3, half_extents: Vec3) -> bool {
        sweep_points(a, b, self.cfg.voxel_m).all(|p| self.box_free(p, half_extents))
    }

    /// [`VoxelMap::segment_free`] leaving out the voxels the box at `a` touches: is the space
    /// the sweep *adds* to the start box free? For a move out of a box that is known to be
    /// safe in some other way (the robot's own box, where the robot physically is).
    pub fn segment_free_beyond_start(&self, a: Vec3, b: Vec3, half_extents: Vec3) -> bool {
        if !(a.is_finite() && b.is_finite() && half_extents.is_finite()) {
            return false;
        }
        let half = half_extents.abs();
        let (start_lo, start_hi) = (self.voxel_of(a - half), self.voxel_of(a + half));
        sweep_points(a, b, self.cfg.voxel_m).all(|p| {
            let (lo, hi) = (self.voxel_of(p - half), self.voxel_of(p + half));
            (lo.z..=hi.z).all(|z| {
                (lo.y..=hi.y).all(|y| {
                    (lo.x..=hi.x).all(|x| {
                        let v = IVec3::new(x, y, z);
                        (v.cmpge(start_lo).all() && v.cmple(start_hi).all()) || self.code(v) == FREE
                    })
                })
            })
        })
    }

    /// Walks the ray from `origin` along `dir` (normalised here) for `max_m` [m] with
    /// [`crate::dda`], the origin's voxel included: counts the unknown and free voxels visited
    /// before the first occupied one, which ends the walk (`hit_occupied`). With `bounds`
    /// `(min, max)` [m], the first voxel outside the voxel range `voxel_of(min) ..=
    /// voxel_of(max)` ends the walk too (uncounted).
    pub fn ray_counts(&self, origin: Vec3, dir: Vec3, max_m: f32, bounds: RayBounds) -> RayCounts {
        let mut cursor = Cursor::new(self);
        walk_ray(origin, dir, max_m, bounds, self.cfg.voxel_m, |v| {
            cursor.code(v)
        })
    }

    /// A dense snapshot of the voxels touching the region `[min, max]` [m]: voxel indices
    /// `voxel_of(min) ..= voxel_of(max)`. Memory: 5 bytes per voxel (state plus summed-area
    /// table), e.g. 4.3 MB for 34 x 34 x 6 m at 0.2 m.
    pub fn dense(&self, min: Vec3, max: Vec3) -> DenseGrid {
        DenseGrid::from_map(self, min, max)
    }

    /// A dense copy of the voxels of `[min, max]` for ray queries only (no summed-area table:
    /// what a gain evaluation reads, at no table cost); as [`VoxelMap::dense`] otherwise.
    pub fn ray_grid(&self, min: Vec3, max: Vec3) -> RayGrid {
        RayGrid::from_map(self, min, max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn map(margin: u32) -> VoxelMap {
        VoxelMap::new(MapConfig {
            occupied_margin_voxels: margin,
            ..MapConfig::default()
        })
        .unwrap()
    }

    /// Recounts the states from the blocks.
    fn recount(m: &VoxelMap) -> (u64, u64) {
        let mut c = (0, 0);
        for b in &m.arena {
            for &code in b.iter() {
                match VoxelState::from_code(code) {
                    VoxelState::Free => c.0 += 1,
                    VoxelState::Occupied => c.1 += 1,
                    VoxelState::Unknown => {}
                }
            }
        }
        c
    }

    /// Integrating on two threads gives the same map as on one: every block, voxel for
    /// voxel, and the counts, over scans from several origins (later scans re-hit earlier
    /// surfaces, so the hit and margin rules meet voxels the other half already set).
    #[test]
    fn two_threads_integrate_the_same_map() {
        let mut bits = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            bits ^= bits << 13;
            bits ^= bits >> 7;
            bits ^= bits << 17;
            (bits >> 40) as f32 / (1u64 << 24) as f32
        };
        // Two threads whatever the environment (`RAYON_NUM_THREADS=1` would test nothing).
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        for margin in [0, 1] {
            let (mut one, mut two) = (map(margin), map(margin));
            for k in 0..4 {
                let origin = Vec3::new(k as f32 * 1.7, -0.3 * k as f32, 1.1);
                // Returns on a rough 9 m x 6 m x 4 m room, some beyond the 50 m ray limit.
                let points: Vec<Vec3> = (0..PARALLEL_MIN_POINTS + 1001)
                    .map(|i| {
                        let d = Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5)
                            .normalize_or(Vec3::X);
                        let wall = (Vec3::new(4.5, 3.0, 2.0) / d.abs().max(Vec3::splat(1e-3)))
                            .min_element();
                        let r = if i % 97 == 0 {
                            60.0
                        } else {
                            wall * (0.9 + 0.1 * next())
                        };
                        origin + d * r
                    })
                    .collect();
                one.integrate(origin, &points);
                pool.install(|| two.integrate_parallel(origin, &points));
                assert!(
                    two.half.is_some(),
                    "the second half went to the other thread"
                );
                assert_eq!(one.counts(), two.counts(), "scan {k}, margin {margin}");
                assert_eq!(recount(&two), two.counts());
                assert_eq!(one.blocks.len(), two.blocks.len());
                for (key, &at) in &one.blocks {
                    let other = two.block(*key).expect("the same blocks");
                    assert!(
                        one.arena[at as usize][..] == other[..],
                        "block {key} after scan {k}"
                    );
                }
            }
            assert_eq!(one.frontier_voxels(), two.frontier_voxels());
        }
    }

    /// Every voxel that is not unknown, with its state, in key order.
    fn states(m: &VoxelMap) -> Vec<(IVec3, VoxelState)> {
        let mut out = Vec::new();
        for (key, &at) in &m.blocks {
            for (i, &code) in m.arena[at as usize].iter().enumerate() {
                if code != UNKNOWN {
                    let l = IVec3::new(
                        i as i32 & BLOCK_MASK,
                        (i as i32 >> 4) & BLOCK_MASK,
                        i as i32 >> 8,
                    );
                    out.push((*key * BLOCK_VOXELS + l, VoxelState::from_code(code)));
                }
            }
        }
        out.sort_by_key(|&(v, _)| (v.x, v.y, v.z));
        out
    }

    fn fast(margin: u32) -> MapConfig {
        MapConfig {
            occupied_margin_voxels: margin,
            integration: Integration::Fast,
            ..MapConfig::default()
        }
    }

    /// A VLP-16-like sweep (16 channels, 2 degrees apart, x 1800 azimuths) on a 3 m x 2.4 m
    /// rectangular tunnel along x, 40 m long, open at both ends (those rays run to 60 m).
    fn tunnel_sweep(origin: Vec3) -> Vec<Vec3> {
        (0..16 * 1800)
            .map(|i| {
                let el = (-15.0 + 2.0 * (i % 16) as f32).to_radians();
                let az = (i / 16) as f32 * 0.2f32.to_radians();
                let d = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
                let to_wall = |lo: f32, hi: f32, p: f32, d: f32| {
                    if d > 0.0 {
                        (hi - p) / d
                    } else if d < 0.0 {
                        (lo - p) / d
                    } else {
                        f32::INFINITY
                    }
                };
                let r = to_wall(-1.5, 1.5, origin.y, d.y)
                    .min(to_wall(0.0, 2.4, origin.z, d.z))
                    .min(to_wall(-20.0, 20.0, origin.x, d.x).max(60.0));
                origin + d * r
            })
            .collect()
    }

    /// Fast integration on two threads is the map it makes on one (each half on its own
    /// sets), block for block and count for count, over scans from several poses.
    #[test]
    fn fast_integration_is_the_same_on_two_threads() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        for margin in [0, 1] {
            let (mut one, mut two) = (
                VoxelMap::new(fast(margin)).unwrap(),
                VoxelMap::new(fast(margin)).unwrap(),
            );
            for k in 0..3 {
                let origin = Vec3::new(k as f32 * 0.9 - 1.0, 0.13 * k as f32, 1.1);
                let scan = tunnel_sweep(origin);
                one.integrate(origin, &scan);
                pool.install(|| two.integrate_parallel(origin, &scan));
                assert!(
                    two.half.is_some(),
                    "the second half went to the other thread"
                );
                assert_eq!(one.counts(), two.counts(), "scan {k}, margin {margin}");
                assert_eq!(recount(&two), two.counts());
                assert_eq!(states(&one), states(&two), "scan {k}, margin {margin}");
                let keys = |m: &VoxelMap| {
                    let mut k: Vec<_> = m.blocks.keys().map(|v| (v.x, v.y, v.z)).collect();
                    k.sort_unstable();
                    k
                };
                assert_eq!(keys(&one), keys(&two), "the same blocks");
            }
        }
    }

    /// On a real sweep, fast integration marks the same surfaces and frees less than exact
    /// integration (the carving near the sensor is left to the first rays through it), and
    /// nothing that exact integration leaves unknown, away from the walk's ties.
    #[test]
    fn fast_integration_keeps_the_surfaces_and_frees_less() {
        let origin = Vec3::new(0.33, 0.07, 1.13);
        let scan = tunnel_sweep(origin);
        let mut exact = map(1);
        let mut quick = VoxelMap::new(fast(1)).unwrap();
        exact.integrate(origin, &scan);
        quick.integrate(origin, &scan);
        let (occ_fast, occ_exact) = (quick.occupied_voxels(), exact.occupied_voxels());
        let only_exact: Vec<_> = occ_exact
            .iter()
            .filter(|v| !occ_fast.contains(v))
            .take(8)
            .collect();
        let only_fast: Vec<_> = occ_fast
            .iter()
            .filter(|v| !occ_exact.contains(v))
            .take(8)
            .collect();
        assert!(
            occ_fast == occ_exact,
            "{} vs {}: only exact {only_exact:?}, only fast {only_fast:?}",
            occ_fast.len(),
            occ_exact.len()
        );
        let (free_exact, free_fast) = (exact.counts().0, quick.counts().0);
        assert!(free_fast < free_exact, "{free_fast} of {free_exact}");
        let not_in_exact = states(&quick)
            .iter()
            .filter(|&&(v, _)| exact.state_at(v) == VoxelState::Unknown)
            .count();
        assert!(
            not_in_exact * 1000 <= free_fast as usize,
            "{not_in_exact} of {free_fast}"
        );
    }

    /// A fast ray meeting no voxel an earlier ray visited is walked whole, as exactly; one
    /// along an earlier ray stops on its `fast_max_consecutive_collisions` + 1st visited
    /// voxel in a row, and leaves unknown what only it would have freed beyond.
    #[test]
    fn a_fast_ray_stops_on_voxels_already_visited() {
        let origin = Vec3::new(0.1, 0.1, 0.1);
        let a = Vec3::new(10.1, 0.1, 0.1);
        // Along a but 1 m shorter, and a lateral ray.
        let b = Vec3::new(9.1, 0.1, 0.1);
        let c = Vec3::new(0.1, 6.1, 0.1);
        for limit in [0, 2, 5] {
            let cfg = MapConfig {
                fast_max_consecutive_collisions: limit,
                ..fast(0)
            };
            let mut m = VoxelMap::new(cfg).unwrap();
            m.integrate_fast(origin, &[a, b, c]);
            let mut e = map(0);
            e.integrate(origin, &[a, b, c]);
            assert_eq!(states(&m), states(&e), "limit {limit}");
        }
        // Only visited voxels in a row count: runs of two do not stop a ray (limit 2), a run
        // of three does, on its third voxel.
        for (visited, freed) in [(vec![40, 41, 30, 31, 20, 21], 50), (vec![42, 41, 40], 9)] {
            let mut m = VoxelMap::new(fast(0)).unwrap();
            let mut sets = FastSets::default();
            let mut cache = BlockCache::default();
            for x in visited {
                let (key, i) = split(IVec3::new(x, 0, 0));
                let at = cache.index(&mut m, key);
                sets.enter(at);
                sets.visit(at, i);
            }
            // Walked back from a's hit voxel (50, not freed): 49, 48, ...
            m.fast_ray(a, origin, true, &mut sets, &mut cache);
            assert_eq!(m.counts().0, freed);
        }
        // The stop leaves voxels unknown: `d` climbs one row (y) at voxel x = 25, `e` at 15
        // and again at 45. Walked back from its end, `e` meets `d`'s row at x = 45 and stops
        // on its third visited voxel (43), so its voxels x = 15..=24 of row 1, which `d` never
        // visited (it is in row 0 there), stay unknown; exactly, or with a limit beyond the
        // ray's length, they are freed. No ray passes a voxel's edge (no tie to break).
        let d = Vec3::new(10.1, 0.3, 0.1);
        let e = Vec3::new(12.1, 0.5, 0.1);
        let mut exact = map(0);
        exact.integrate(origin, &[d, e]);
        let mut stopped = VoxelMap::new(fast(0)).unwrap();
        stopped.integrate_fast(origin, &[d, e]);
        let mut unlimited = VoxelMap::new(MapConfig {
            fast_max_consecutive_collisions: 1000,
            ..fast(0)
        })
        .unwrap();
        unlimited.integrate_fast(origin, &[d, e]);
        assert_eq!(states(&unlimited), states(&exact));
        assert_eq!(stopped.occupied_voxels(), exact.occupied_voxels());
        assert_eq!(stopped.counts().0 + 10, exact.counts().0);
        for x in 15..=24 {
            assert_eq!(
                stopped.state_at(IVec3::new(x, 1, 0)),
                VoxelState::Unknown,
                "x {x}"
            );
            assert_eq!(
                exact.state_at(IVec3::new(x, 1, 0)),
                VoxelState::Free,
                "x {x}"
            );
        }
    }

    /// A return within range and one beyond it in the same start cell are both integrated:
    /// the first does not make the second's ray (or hit) redundant.
    #[test]
    fn a_hit_and_a_far_point_in_one_start_cell_both_count() {
        let origin = Vec3::new(0.05, 0.05, 0.05);
        // 5.02 m (beyond max_ray_m 5) and 4.99 m away, both in voxel 25's first half cell.
        let (far, hit) = (Vec3::new(5.07, 0.05, 0.05), Vec3::new(5.04, 0.05, 0.05));
        for order in [[far, hit], [hit, far]] {
            let mut m = VoxelMap::new(MapConfig {
                max_ray_m: 5.0,
                ..fast(0)
            })
            .unwrap();
            m.integrate_fast(origin, &order);
            assert_eq!(
                m.state_at(IVec3::new(25, 0, 0)),
                VoxelState::Occupied,
                "{order:?}"
            );
        }
    }

    #[test]
    fn frontier_voxels_are_free_voxels_facing_unknown() {
        let mut m = map(0);
        // A free 3 x 1 x 1 row inside an occupied shell, except one open end at x = 3 and a
        // free voxel across a block boundary (x = 15 | 16) facing unknown on all sides.
        for x in -1..=3 {
            for y in -1..=1 {
                for z in -1..=1 {
                    m.set_state_at(IVec3::new(x, y, z), VoxelState::Occupied);
                }
            }
        }
        for x in 0..3 {
            m.set_state_at(IVec3::new(x, 0, 0), VoxelState::Free);
        }
        m.set_state_at(IVec3::new(3, 0, 0), VoxelState::Unknown);
        m.set_state_at(IVec3::new(15, 0, 0), VoxelState::Free);
        m.set_state_at(IVec3::new(16, 0, 0), VoxelState::Free);
        assert_eq!(
            m.frontier_voxels(),
            vec![
                IVec3::new(2, 0, 0),
                IVec3::new(15, 0, 0),
                IVec3::new(16, 0, 0)
            ]
        );
        // Closing the open end leaves only the lone pair.
        m.set_state_at(IVec3::new(3, 0, 0), VoxelState::Occupied);
        assert_eq!(m.frontier_voxels().len(), 2);
    }

    #[test]
    fn a_move_out_of_a_blocked_start_box_checks_only_what_it_adds() {
        let mut m = map(0);
        // Free slab x, y in 0..20 voxels, z in 0..10; one occupied voxel at the start box's
        // low-y edge and one in the way of a move towards -x.
        for x in 0..20 {
            for y in 0..20 {
                for z in 0..10 {
                    m.set_state_at(IVec3::new(x, y, z), VoxelState::Free);
                }
            }
        }
        let half = Vec3::new(0.3, 0.3, 0.3);
        let start = Vec3::new(2.0, 1.2, 1.0);
        m.set_state_at(
            m.voxel_of(start - Vec3::new(0.0, 0.3, 0.0)),
            VoxelState::Occupied,
        );
        assert!(!m.box_free(start, half));
        // Straight segment checks fail at the start; the move away in +y adds free voxels only.
        let away = start + Vec3::new(0.0, 0.4, 0.0);
        assert!(!m.segment_free(start, away, half));
        assert!(m.segment_free_beyond_start(start, away, half));
        // A move in -x sweeps new voxels along the low-y edge: blocked by a second obstacle.
        m.set_state_at(m.voxel_of(Vec3::new(1.5, 0.95, 1.0)), VoxelState::Occupied);
        assert!(!m.segment_free_beyond_start(start, start - Vec3::new(0.4, 0.0, 0.0), half));
        // Unknown space added by the move blocks too; NaN is refused.
        m.set_state_at(m.voxel_of(Vec3::new(2.0, 1.8, 1.0)), VoxelState::Unknown);
        assert!(!m.segment_free_beyond_start(start, away, half));
        assert!(!m.segment_free_beyond_start(start, Vec3::NAN, half));
    }

    #[test]
    fn voxel_indexing_floors_and_centres() {
        let m = map(0);
        assert_eq!(m.voxel_of(Vec3::new(0.1, -0.1, 0.39)), IVec3::new(0, -1, 1));
        assert_eq!(
            m.voxel_of(Vec3::new(-3.3, 3.2, 0.0)),
            IVec3::new(-17, 16, 0)
        );
        let c = m.center_of(IVec3::new(-1, 2, 0));
        assert!((c - Vec3::new(-0.1, 0.5, 0.1)).length() < 1e-6);
        assert_eq!(m.voxel_of(c), IVec3::new(-1, 2, 0));
        assert_eq!(m.state(Vec3::ZERO), VoxelState::Unknown);
        assert!(
            VoxelMap::new(MapConfig {
                voxel_m: 5.0,
                ..MapConfig::default()
            })
            .is_err()
        );
    }

    #[test]
    fn a_single_ray_frees_its_voxels_and_marks_the_hit() {
        let mut m = map(0);
        let o = Vec3::new(0.1, 0.1, 0.1);
        m.integrate(o, &[Vec3::new(2.1, 0.1, 0.1)]);
        for x in 0..10 {
            assert_eq!(m.state_at(IVec3::new(x, 0, 0)), VoxelState::Free, "x = {x}");
        }
        assert_eq!(m.state_at(IVec3::new(10, 0, 0)), VoxelState::Occupied);
        assert_eq!(m.state_at(IVec3::new(11, 0, 0)), VoxelState::Unknown);
        assert_eq!(m.state_at(IVec3::new(-1, 0, 0)), VoxelState::Unknown);
        assert_eq!(m.state_at(IVec3::new(5, 1, 0)), VoxelState::Unknown);
        assert_eq!(m.counts(), (10, 1));
        assert_eq!(m.occupied_voxels(), vec![IVec3::new(10, 0, 0)]);
        assert_eq!(m.block_count(), 1);
        // Integration is idempotent.
        m.integrate(o, &[Vec3::new(2.1, 0.1, 0.1)]);
        assert_eq!(m.counts(), (10, 1));
    }

    #[test]
    fn a_hit_dilates_its_neighbourhood_with_the_default_margin() {
        let mut m = map(1);
        assert_eq!(m.config().occupied_margin_voxels, 1);
        // The hit voxel (0, 0, 0) sits on a block corner: the cube spans eight blocks.
        m.integrate(Vec3::new(-1.9, 0.1, 0.1), &[Vec3::new(0.1, 0.1, 0.1)]);
        for z in -1..=1 {
            for y in -1..=1 {
                for x in -1..=1 {
                    assert_eq!(m.state_at(IVec3::new(x, y, z)), VoxelState::Occupied);
                }
            }
        }
        assert_eq!(m.state_at(IVec3::new(-2, 0, 0)), VoxelState::Free);
        assert_eq!(m.state_at(IVec3::new(2, 0, 0)), VoxelState::Unknown);
        // Voxels -10..=-2 stay free; -1 was freed, then dilated.
        assert_eq!(m.counts(), (9, 27));
        assert_eq!(m.counts(), recount(&m));
        assert_eq!(m.block_count(), 8);
        // The same hit inside a block (fast path) gives the same shape.
        let mut n = map(1);
        n.integrate(Vec3::new(3.3, 1.7, 1.7), &[Vec3::new(1.7, 1.7, 1.7)]);
        assert_eq!(n.counts().1, 27);
        assert_eq!(n.counts(), recount(&n));
        assert_eq!(n.occupied_voxels()[0], IVec3::new(7, 7, 7));
    }

    #[test]
    fn occupied_stays_after_a_grazing_free_ray() {
        let mut m = map(0);
        let wall = Vec3::new(1.1, 0.1, 0.1);
        m.integrate(Vec3::new(0.1, 0.1, 0.1), &[wall]);
        assert_eq!(m.state(wall), VoxelState::Occupied);
        // A ray from elsewhere passes through the wall voxel to a hit beyond it.
        m.integrate(Vec3::new(1.1, -1.9, 0.1), &[Vec3::new(1.1, 2.1, 0.1)]);
        assert_eq!(m.state(wall), VoxelState::Occupied);
        assert_eq!(m.state(Vec3::new(1.1, -0.3, 0.1)), VoxelState::Free);
        assert_eq!(m.state(Vec3::new(1.1, 2.1, 0.1)), VoxelState::Occupied);
        assert_eq!(m.counts(), recount(&m));
        // And a return beyond the range, too.
        m.integrate(Vec3::new(1.1, -1.9, 0.1), &[Vec3::new(1.1, 100.0, 0.1)]);
        assert_eq!(m.state(wall), VoxelState::Occupied);
    }

    #[test]
    fn returns_beyond_the_range_clear_only_up_to_it() {
        let mut m = VoxelMap::new(MapConfig {
            max_ray_m: 2.0,
            ..MapConfig::default()
        })
        .unwrap();
        let o = Vec3::new(0.1, 0.1, 0.1);
        let far = Vec3::new(10.1, 0.1, 0.1);
        m.integrate(o, &[far]);
        // 0.1 + 2.0 = 2.1 m lies in voxel 10.
        for x in 0..=10 {
            assert_eq!(m.state_at(IVec3::new(x, 0, 0)), VoxelState::Free, "x = {x}");
        }
        assert_eq!(m.state_at(IVec3::new(11, 0, 0)), VoxelState::Unknown);
        assert_eq!(m.state(far), VoxelState::Unknown);
        assert_eq!(m.counts(), (11, 0));
        // Exactly at the range is a hit.
        m.integrate(Vec3::new(0.1, 0.5, 0.1), &[Vec3::new(2.1, 0.5, 0.1)]);
        assert_eq!(m.state(Vec3::new(2.1, 0.5, 0.1)), VoxelState::Occupied);
        // Non-finite input is ignored.
        m.integrate(o, &[Vec3::NAN]);
        m.integrate(Vec3::INFINITY, &[far]);
        assert_eq!(m.counts(), recount(&m));
    }

    /// Row y = z = 0: voxels 0..5 free, 5..8 unknown, 8 occupied, 9.. free.
    fn gain_row() -> VoxelMap {
        let mut m = map(1);
        for x in 0..5 {
            m.set_state_at(IVec3::new(x, 0, 0), VoxelState::Free);
        }
        m.set_state_at(IVec3::new(8, 0, 0), VoxelState::Occupied);
        for x in 9..20 {
            m.set_state_at(IVec3::new(x, 0, 0), VoxelState::Free);
        }
        m
    }

    #[test]
    fn a_gain_ray_counts_its_voxels() {
        let m = gain_row();
        assert_eq!(m.counts(), (16, 1));
        let o = m.center_of(IVec3::ZERO);
        let want = RayCounts {
            unknown: 3,
            free: 5,
            hit_occupied: true,
        };
        assert_eq!(m.ray_counts(o, Vec3::X, 20.0, None), want);
        // dir is normalised.
        assert_eq!(m.ray_counts(o, Vec3::X * 3.0, 20.0, None), want);
        assert_eq!(
            m.dense(Vec3::splat(-1.0), Vec3::splat(5.0))
                .ray_counts(o, Vec3::X, 20.0, None),
            want
        );
        // A short ray: origin voxel plus 6 more (0.1 + 1.3 = 1.4 m, voxel 7).
        let short = m.ray_counts(o, Vec3::X, 1.3, None);
        assert_eq!(
            short,
            RayCounts {
                unknown: 3,
                free: 5,
                hit_occupied: false
            }
        );
        // Bounds end the walk before the wall: voxels 0..=6 only.
        let b = Some((Vec3::new(-1.0, -1.0, -1.0), Vec3::new(1.3, 1.0, 1.0)));
        assert_eq!(
            m.ray_counts(o, Vec3::X, 20.0, b),
            RayCounts {
                unknown: 2,
                free: 5,
                hit_occupied: false
            }
        );
        // Backwards: unknown all the way (20 m from 0.1 m: voxels 0 down to -100).
        assert_eq!(
            m.ray_counts(o, -Vec3::X, 20.0, None),
            RayCounts {
                unknown: 100,
                free: 1,
                hit_occupied: false
            }
        );
        // Degenerate rays.
        assert_eq!(m.ray_counts(o, Vec3::ZERO, 20.0, None).free, 1);
        assert_eq!(
            m.ray_counts(Vec3::NAN, Vec3::X, 20.0, None),
            RayCounts::default()
        );
    }

    #[test]
    fn set_state_keeps_counts() {
        let mut m = gain_row();
        m.set_state_at(IVec3::new(8, 0, 0), VoxelState::Free);
        m.set_state_at(IVec3::new(0, 0, 0), VoxelState::Unknown);
        m.set_state_at(IVec3::new(100, 0, 0), VoxelState::Unknown);
        assert_eq!(m.counts(), (16, 0));
        assert_eq!(m.counts(), recount(&m));
        m.clear();
        assert_eq!((m.counts(), m.block_count()), ((0, 0), 0));
        assert_eq!(m.block_bounds(), None);
    }

    /// Free voxels x 0..40, y -3..=3, z -2..=2: a corridor from x = 0 to 8 m.
    fn corridor() -> VoxelMap {
        let mut m = map(1);
        for z in -2..=2 {
            for y in -3..=3 {
                for x in 0..40 {
                    m.set_state_at(IVec3::new(x, y, z), VoxelState::Free);
                }
            }
        }
        m
    }

    #[test]
    fn boxes_in_a_corridor() {
        let mut m = corridor();
        let half = Vec3::new(0.25, 0.25, 0.15);
        let at = |x: f32| Vec3::new(x, 0.1, 0.1);
        assert!(m.box_free(at(1.0), half));
        assert!(m.segment_free(at(0.5), at(7.5), half));
        // Out of the corridor's end: unknown blocks.
        assert!(!m.box_free(at(7.9), half));
        assert!(!m.segment_free(at(0.5), at(8.5), half));
        // Too wide: y -0.15 - 0.5 = -0.65 touches voxel y = -4 (unknown).
        assert!(!m.box_free(at(1.0), Vec3::new(0.25, 0.75, 0.15)));
        // One occupied voxel in the way.
        m.set_state_at(IVec3::new(20, 1, 0), VoxelState::Occupied);
        assert!(!m.box_free(at(4.1), half));
        assert!(m.box_free(at(3.5), half));
        assert!(!m.segment_free(at(0.5), at(7.5), half));
        assert!(m.segment_free(at(0.5), at(3.5), half));
        // One unknown voxel in the way.
        m.set_state_at(IVec3::new(20, 1, 0), VoxelState::Unknown);
        assert!(!m.box_free(at(4.1), half));
        m.set_state_at(IVec3::new(20, 1, 0), VoxelState::Free);
        assert!(m.segment_free(at(0.5), at(7.5), half));
        // The dense snapshot agrees.
        let d = m.dense(Vec3::new(-1.0, -1.0, -1.0), Vec3::new(9.0, 1.0, 1.0));
        assert!(d.segment_free(at(0.5), at(7.5), half));
        assert!(!d.box_free(at(7.9), half));
        assert!(!m.box_free(Vec3::NAN, half));
        assert!(!d.box_free(Vec3::NAN, half));
    }

    /// The unit direction at azimuth `az` and elevation `el` [rad].
    fn toward(az: f32, el: f32) -> Vec3 {
        Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
    }

    /// Returns on a sphere of `radius_m` around `origin`: 21 channels 2 degrees apart (to 20
    /// degrees) x 900 azimuths, a place known around the sensor once integrated.
    fn known_room(origin: Vec3, radius_m: f32) -> Vec<Vec3> {
        (0..21 * 900)
            .map(|i| {
                let el = (-20.0 + 2.0 * (i % 21) as f32).to_radians();
                let az = (i / 21) as f32 * 0.4f32.to_radians();
                origin + toward(az, el) * radius_m
            })
            .collect()
    }

    fn pt(r: f32) -> impl Strategy<Value = Vec3> {
        (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn integration_is_order_independent_and_counts_hold(
            origin in pt(2.0),
            hits in proptest::collection::vec(pt(6.0), 1..60),
            margin in 0u32..=2,
        ) {
            let cfg = MapConfig { occupied_margin_voxels: margin, max_ray_m: 5.0, ..MapConfig::default() };
            let mut fwd = VoxelMap::new(cfg.clone()).unwrap();
            let mut rev = VoxelMap::new(cfg).unwrap();
            fwd.integrate(origin, &hits);
            for h in hits.iter().rev() {
                rev.integrate(origin, std::slice::from_ref(h));
            }
            prop_assert_eq!(fwd.counts(), recount(&fwd));
            prop_assert_eq!(fwd.counts(), rev.counts());
            prop_assert_eq!(fwd.occupied_voxels(), rev.occupied_voxels());
            for h in &hits {
                if (*h - origin).length() <= 5.0 {
                    prop_assert_eq!(fwd.state(*h), VoxelState::Occupied);
                }
            }
        }

        /// Exact integration against the walk itself: with no margin, the free voxels are
        /// those of the rays' walks ([`Dda`], its voxels in its order) but the hits' own, and
        /// the occupied ones are the hits'. Rays of up to 9 m from anywhere in a 3.2 m block
        /// cross block faces in every direction, which the integration's per-block moves
        /// must follow.
        #[test]
        fn exact_integration_frees_the_walks_voxels(
            origin in pt(3.2),
            ends in proptest::collection::vec(pt(9.0), 1..200),
        ) {
            let max_m = 6.0;
            let cfg = MapConfig { occupied_margin_voxels: 0, max_ray_m: max_m, ..MapConfig::default() };
            let mut map = VoxelMap::new(cfg).unwrap();
            map.integrate(origin, &ends);
            let mut hit = HashSet::new();
            let mut walked = HashSet::new();
            for &p in &ends {
                let (end, is_hit) = ray_end(origin, p, max_m).unwrap();
                let walk: Vec<IVec3> = Dda::new(origin, end, 0.2).collect();
                let keep = walk.len() - usize::from(is_hit);
                walked.extend(walk[..keep].iter().copied());
                if is_hit {
                    hit.insert(map.voxel_of(p));
                }
            }
            let mut expected: Vec<(IVec3, VoxelState)> = walked
                .difference(&hit)
                .map(|&v| (v, VoxelState::Free))
                .chain(hit.iter().map(|&v| (v, VoxelState::Occupied)))
                .collect();
            expected.sort_by_key(|&(v, _)| (v.x, v.y, v.z));
            prop_assert_eq!(states(&map), expected);
            prop_assert_eq!(map.counts(), recount(&map));
        }

        /// Fast integration marks the surfaces exact integration marks (a point it skips
        /// shares its voxel with an earlier one: start cells lie within voxels, whatever the
        /// factor), and frees only voxels of its rays' walks back to the sensor.
        #[test]
        fn fast_integration_marks_every_surface(
            origin in pt(2.0),
            hits in proptest::collection::vec(pt(6.0), 1..300),
            margin in 0u32..=2,
            subsampling in prop_oneof![(1u32..=4).prop_map(|k| k as f32), 1.0..16.0f32],
        ) {
            let exact_cfg = MapConfig { occupied_margin_voxels: margin, max_ray_m: 5.0, ..MapConfig::default() };
            let cfg = MapConfig { fast_start_subsampling: subsampling, ..fast(margin) };
            let cfg = MapConfig { max_ray_m: 5.0, ..cfg };
            let mut exact = VoxelMap::new(exact_cfg).unwrap();
            let mut quick = VoxelMap::new(cfg).unwrap();
            // Each point twice in a row (the start rule skips the second, in the same half),
            // then a point a few millimetres across the nearest voxel face in x, and one just
            // this side of it: start cells straddling faces would mark a hit voxel twice or
            // drop one.
            let scan: Vec<Vec3> = hits
                .iter()
                .flat_map(|&h| {
                    let face = (h.x / 0.2).round() * 0.2;
                    [h, h, Vec3::new(face + 0.003, h.y, h.z), Vec3::new(face - 0.003, h.y, h.z)]
                })
                .collect();
            exact.integrate(origin, &scan);
            quick.integrate(origin, &scan);
            prop_assert_eq!(quick.counts(), recount(&quick));
            prop_assert_eq!(quick.occupied_voxels(), exact.occupied_voxels());
            let walked: HashSet<IVec3> = scan
                .iter()
                .flat_map(|&h| {
                    let d = h - origin;
                    let end = if d.length() <= 5.0 { h } else { origin + d * (5.0 / d.length()) };
                    Dda::new(end, origin, 0.2)
                })
                .collect();
            for (v, state) in states(&quick) {
                prop_assert!(state == VoxelState::Occupied || walked.contains(&v), "{:?} freed off every walk", v);
            }
        }

        /// A lane index names its voxel's block and place in the block as the map splits
        /// the voxel, anywhere in the box around any block-aligned corner.
        #[test]
        fn lane_indices_name_blocks_and_places(
            corner in (-1000..1000i32, -1000..1000i32, -1000..1000i32),
            d in (0..512i32, 0..512i32, 0..16384i32),
        ) {
            let corner = IVec3::new(corner.0, corner.1, corner.2) * BLOCK_VOXELS;
            let d = IVec3::new(d.0, d.1, d.2);
            let idx = lane_index(d);
            prop_assert!(in_lane_box(corner + d, corner));
            prop_assert_eq!(
                split(corner + d),
                ((corner >> BLOCK_SHIFT) + lane_block(idx & LANE_BLOCK_BITS), lane_local(idx))
            );
        }

        /// The rays walked in lockstep (their hits marked after the fan) make the map the
        /// walks alone make (each hit marked after its ray): the same blocks, voxel for voxel,
        /// and the same counts, with jumps (a room known around the sensor), rays beyond the
        /// lane box and the ray limit, non-finite returns, voxels lowered by `set_state_at`,
        /// sensors far out or at the ends of the lattice, and every margin and voxel size.
        #[test]
        fn lockstep_walks_make_the_same_map(
            origin in prop_oneof![
                4 => pt(2.0),
                4 => (-40_000..40_000i32, -40_000..40_000i32, -2000..2000i32)
                    .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.2 + 0.05),
                // Sensors whose lane box would leave the lattice (walks alone).
                1 => Just(Vec3::new(-4.294_967e8, 1.0, 0.5)),
                1 => Just(Vec3::new(3.0, 4.294_967e8, 0.5)),
            ],
            rays in proptest::collection::vec((0.0..6.3f32, -0.6..0.6f32, 0.01..70.0f32), 1..300),
            known_m in 0.0..4.0f32,
            margin in 0u32..=3,
            voxel_m in prop_oneof![Just(0.2f32), 0.05..0.5f32],
            lowered in proptest::collection::vec((-20..20i32, -20..20i32, -5..5i32), 0..20),
        ) {
            let cfg = MapConfig {
                occupied_margin_voxels: margin,
                voxel_m,
                ..MapConfig::default()
            };
            let room = known_room(origin, known_m);
            let scan: Vec<Vec3> = rays
                .iter()
                .cycle()
                .take(voxel::JUMP_MIN_POINTS.max(rays.len()))
                .enumerate()
                .map(|(i, &(az, el, r))| {
                    if i % 97 == 5 {
                        Vec3::new(f32::NAN, 0.0, 0.0)
                    } else {
                        origin + toward(az, el) * r
                    }
                })
                .collect();
            let mut by_lanes = VoxelMap::new(cfg.clone()).unwrap();
            let mut alone = VoxelMap::new(cfg).unwrap();
            for (m, lanes) in [(&mut by_lanes, true), (&mut alone, false)] {
                for points in [&room, &scan] {
                    let skip_m = m.known_start_m(origin, points);
                    m.integrate_jumping_by(origin, points, skip_m, lanes);
                    // Voxels lowered (hits' neighbourhoods among them) before the next scan.
                    let sensor = m.voxel_of(origin);
                    for v in lowered.iter().filter_map(|&(x, y, z)| sensor.checked_add(IVec3::new(x, y, z))) {
                        m.set_state_at(v, VoxelState::Unknown);
                    }
                }
            }
            prop_assert_eq!(by_lanes.counts(), alone.counts());
            prop_assert_eq!(by_lanes.counts(), recount(&by_lanes));
            prop_assert_eq!(by_lanes.blocks.len(), alone.blocks.len());
            for (key, &at) in &alone.blocks {
                let other = by_lanes.block(*key);
                prop_assert!(other == Some(&*alone.arena[at as usize]), "block {}", key);
            }
        }

        /// A place known around the sensor (a dense fan of returns on a sphere first), then a
        /// scan: its rays jump the known start, on one thread or two, and the map is the one
        /// integration without jumps makes, voxel for voxel and count for count. Steep scans
        /// climb beyond the fan the first scan knew.
        #[test]
        fn a_jumped_start_makes_the_same_map(
            origin in prop_oneof![
                pt(1.0),
                (-10..10i32, -10..10i32, -10..10i32)
                    .prop_map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * 0.1),
            ],
            sphere_m in 1.0..3.0f32,
            rays in proptest::collection::vec((0.0..6.3f32, -0.26..0.26f32, 0.05..8.0f32), 1..400),
            steep in any::<bool>(),
            margin in 0u32..=2,
            two_threads in any::<bool>(),
        ) {
            let cfg = MapConfig { occupied_margin_voxels: margin, max_ray_m: 6.0, ..MapConfig::default() };
            let known = known_room(origin, sphere_m);
            let climb = if steep { 2.3 } else { 1.0 };
            // Enough rays for the jump (voxel::JUMP_MIN_POINTS), each repeated.
            let scan: Vec<Vec3> = rays
                .iter()
                .cycle()
                .take(voxel::JUMP_MIN_POINTS.max(4 * PARALLEL_MIN_POINTS / 3))
                .map(|&(az, el, r)| origin + toward(az, el * climb) * r)
                .collect();
            let mut jumped = VoxelMap::new(cfg.clone()).unwrap();
            let mut plain = VoxelMap::new(cfg).unwrap();
            for (m, jump) in [(&mut jumped, true), (&mut plain, false)] {
                for points in [&known, &scan] {
                    if !jump {
                        m.integrate_jumping(origin, points, 0.0);
                    } else if two_threads {
                        m.integrate_parallel(origin, points);
                    } else {
                        m.integrate(origin, points);
                    }
                }
            }
            if !steep {
                let start = jumped.known_start_m(origin, &scan);
                prop_assert!(start > 0.5, "only {start} m known");
            }
            prop_assert_eq!(jumped.counts(), plain.counts());
            prop_assert_eq!(jumped.counts(), recount(&jumped));
            let (lo, hi) = (IVec3::splat(-60), IVec3::splat(60));
            for z in lo.z..hi.z {
                for y in lo.y..hi.y {
                    for x in lo.x..hi.x {
                        let v = IVec3::new(x, y, z);
                        prop_assert_eq!(jumped.code(v), plain.code(v), "voxel {}", v);
                    }
                }
            }
        }
    }
}
