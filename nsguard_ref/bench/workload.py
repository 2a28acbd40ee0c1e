"""The bench's workload: varied urban scenes, packed, from a seed."""

from __future__ import annotations

import numpy as np

from nsguard_ref.fast import LIGHT_ABSENT, SceneBatch
from nsguard_ref.scene import DETECTION_CLASSES, TRAFFIC_LIGHT_STATES

# ----------------------------------------------------------------------------- the workload


def synthetic_batch(
    seed: int,
    size: int,
    *,
    max_waypoints: int = 8,
    max_detections: int = 4,
    max_radar: int = 4,
) -> SceneBatch:
    """A seeded batch of varied urban scenes, generated directly as arrays.

    Each lane: ego speed 0–30 m/s (5 % standing), a curving path of 1..``max_waypoints`` points
    (20 % with a lateral excursion of 1–3 m over four points: bypass intent), up to
    ``max_detections`` detections (60 % near the path, 40 % anywhere within ±20 m; every class;
    confidence uniform; half with a velocity), up to ``max_radar`` returns (half near a detection,
    half near the path), a traffic light in half the lanes (every state, stop line −5..80 m,
    confidences sometimes absent), a speed limit in half, a wheelbase override in a fifth. 10 % of
    the proposals sit on a corner of u (−1, 0, 1).

    Parameters
    ----------
    seed
        Seed of :func:`numpy.random.default_rng`: the same seed gives the same batch.
    size
        Number of lanes (scenes).
    max_waypoints, max_detections, max_radar
        Padded widths T, K, R.

    Returns
    -------
    SceneBatch
        Valid by construction (the constructor validates it).
    """
    rng = np.random.default_rng(seed)
    b, t, k, r = size, max_waypoints, max_detections, max_radar
    speed = rng.uniform(0.0, 30.0, b)
    speed[rng.random(b) < 0.05] = 0.0
    wheelbase = np.where(rng.random(b) < 0.2, rng.uniform(1.0, 5.0, b), np.nan)
    pu = rng.uniform(-1.0, 1.0, b)
    ps = rng.uniform(-1.0, 1.0, b)
    corner = rng.random(b) < 0.1
    pu[corner] = rng.choice(np.array([-1.0, 0.0, 1.0]), int(corner.sum()))
    n_wp = rng.integers(1, t + 1, b)
    wmask = np.arange(t)[None, :] < n_wp[:, None]
    wx = np.cumsum(rng.uniform(1.5, 6.0, (b, t)), axis=1)
    curve = rng.uniform(-0.03, 0.03, b)
    wy = curve[:, None] * wx * wx
    excursion = rng.random(b) < 0.2
    offset = rng.choice(np.array([-1.0, 1.0]), b) * rng.uniform(1.0, 3.0, b)
    start = rng.integers(0, t, b)
    cols = np.arange(t)[None, :]
    run = (cols >= start[:, None]) & (cols < start[:, None] + 4)
    wy = wy + np.where(excursion[:, None] & run, offset[:, None], 0.0)
    n_det = rng.integers(0, k + 1, b)
    dmask = np.arange(k)[None, :] < n_det[:, None]
    near = rng.random((b, k)) < 0.6
    dx = np.where(near, rng.uniform(-5.0, 60.0, (b, k)), rng.uniform(-50.0, 150.0, (b, k)))
    dy = np.where(
        near, curve[:, None] * dx * dx + rng.normal(0.0, 1.5, (b, k)), rng.uniform(-20.0, 20.0, (b, k))
    )
    has_v = rng.random((b, k)) < 0.5
    n_rad = rng.integers(0, r + 1, b)
    rmask = np.arange(r)[None, :] < n_rad[:, None]
    on_det = (rng.random((b, r)) < 0.5) & (k > 0)
    src = rng.integers(0, max(k, 1), (b, r))
    lanes = np.arange(b)[:, None]
    rx_free = rng.uniform(-10.0, 80.0, (b, r))
    rx_det = dx[lanes, src] if k else np.zeros((b, r))
    ry_det = dy[lanes, src] if k else np.zeros((b, r))
    rx = np.where(on_det, rx_det + rng.normal(0.0, 1.0, (b, r)), rx_free)
    ry = np.where(
        on_det,
        ry_det + rng.normal(0.0, 1.0, (b, r)),
        curve[:, None] * rx_free * rx_free + rng.normal(0.0, 2.0, (b, r)),
    )
    light = np.where(rng.random(b) < 0.5, LIGHT_ABSENT, rng.integers(0, len(TRAFFIC_LIGHT_STATES), b))
    return SceneBatch(
        ego_speed_mps=speed,
        wheelbase_m=wheelbase,
        proposal_u=pu,
        proposal_s=ps,
        waypoints_x_m=np.where(wmask, wx, 0.0),
        waypoints_y_m=np.where(wmask, wy, 0.0),
        waypoints_mask=wmask,
        det_x_m=dx,
        det_y_m=dy,
        det_class=rng.integers(0, len(DETECTION_CLASSES), (b, k)),
        det_confidence=rng.uniform(0.0, 1.0, (b, k)),
        det_length_m=rng.uniform(0.3, 6.0, (b, k)),
        det_width_m=rng.uniform(0.3, 2.5, (b, k)),
        det_vx_mps=np.where(has_v, rng.normal(0.0, 5.0, (b, k)), np.nan),
        det_vy_mps=np.where(has_v, rng.normal(0.0, 2.0, (b, k)), np.nan),
        det_mask=dmask,
        radar_x_m=rx,
        radar_y_m=ry,
        radar_radial_mps=rng.normal(-5.0, 8.0, (b, r)),
        radar_mask=rmask,
        light_state=light,
        light_stop_line_m=rng.uniform(-5.0, 80.0, b),
        light_confidence_bev=np.where(rng.random(b) < 0.3, np.nan, rng.uniform(0.0, 1.0, b)),
        light_confidence_detector=np.where(rng.random(b) < 0.3, np.nan, rng.uniform(0.0, 1.0, b)),
        speed_limit_mps=np.where(rng.random(b) < 0.5, np.nan, rng.uniform(5.0, 30.0, b)),
    )
