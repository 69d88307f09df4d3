//! The episode's sensing: the LiDAR and what each sweep feeds (ground-truth coverage, the
//! planners' `observe`, the recorder, the scan window and the volume series).

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use planning::{Planner, Pose, Scan};
use world::{Coverage, Lidar, World};

use crate::record::{RecordError, Recorder};
use crate::result::VolumeSample;

/// The LiDAR with what it feeds: coverage, the planner's scan window, the volume series.
pub(crate) struct Sensors {
    pub(crate) lidar: Lidar,
    pub(crate) coverage: Coverage,
    pub(crate) scans: VecDeque<Arc<Scan>>,
    pub(crate) scan_index: u64,
    pub(crate) seed: u64,
    pub(crate) keep: usize,
    pub(crate) parallel: bool,
    pub(crate) mapping_s: Vec<f64>,
    pub(crate) shadow_mapping_s: Vec<f64>,
    pub(crate) series: Vec<VolumeSample>,
}

impl Sensors {
    /// One sweep from `pose` at (mission, flight) time: coverage, the planner's (and the
    /// shadow's) `observe`, the recorder. True if the sweep observed new volume.
    pub(crate) fn sweep(
        &mut self,
        world: &World,
        pose: Pose,
        (mission_s, flight_s): (f64, f64),
        planner: &mut dyn Planner,
        shadow: Option<&mut dyn Planner>,
        recorder: &mut dyn Recorder,
    ) -> Result<bool, RecordError> {
        let noise_seed = self.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ self.scan_index;
        self.scan_index += 1;
        let ranges = self.lidar.sweep(world, &pose, noise_seed, self.parallel);
        let scan = Arc::new(self.lidar.scan(&ranges, pose, mission_s));
        // Ground truth and the planners' maps read the same sweep and nothing of each other:
        // with two threads, coverage runs beside `observe` (a serial map update, for gb).
        let (coverage, lidar, parallel) = (&mut self.coverage, &self.lidar, self.parallel);
        let mut cover = move || {
            let ends = lidar.ray_ends(&ranges, &pose);
            coverage.integrate(pose.position_m.as_vec3(), &ends, parallel)
        };
        let (mapping_s, shadow_mapping_s) = (&mut self.mapping_s, &mut self.shadow_mapping_s);
        let observe = || {
            let t = Instant::now();
            planner.observe(&scan);
            mapping_s.push(t.elapsed().as_secs_f64());
            if let Some(shadow) = shadow {
                let t = Instant::now();
                shadow.observe(&scan);
                shadow_mapping_s.push(t.elapsed().as_secs_f64());
            }
        };
        let new = if parallel {
            rayon::join(cover, observe).0
        } else {
            observe();
            cover()
        };
        recorder.scan(&scan)?;
        self.scans.push_front(scan);
        self.scans.truncate(self.keep);
        self.series.push(VolumeSample {
            mission_time_s: mission_s,
            flight_time_s: flight_s,
            explored_volume_m3: self.coverage.explored_volume_m3(),
            explored_volume_near_m3: Some(self.coverage.explored_near_volume_m3()),
        });
        Ok(new > 0)
    }
}
