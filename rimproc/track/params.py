"""Parameters of the multi-person tracker (:mod:`rimproc.track.multi`), with what each rule does."""

from __future__ import annotations

from dataclasses import dataclass, field

from rimproc.track.background import BackgroundParams
from rimproc.track.condensation import CondensationParams
from rimproc.track.split import SplitParams
from rimproc.track.threshold import ClusterParams

__all__ = ["METHODS", "TrackerParams"]

#: Tracking methods by name.
METHODS = ("condensation", "threshold")


@dataclass(frozen=True)
class TrackerParams:
    """Parameters of the multi-person tracker.

    Attributes
    ----------
    method : {"condensation", "threshold"}
    background : BackgroundParams
    background_max_frames : int
        The background of a longer recording is estimated from this many frames spread evenly
        over it (the far mode is a share of each pixel's time, which they keep; all frames of a
        long recording would not fit in memory) ...
    background_memory_bytes : float
        ... and from no more frames than the estimate's working memory (some
        ``BACKGROUND_COPIES`` float64 copies of its frames) fits in, but at least
        ``background_min_frames``: 600 frames of 176 x 144 take 1.1 GB, of 640 x 576 (a depth
        camera of today) 16 GB.
    background_min_frames : int
    gate_m : float
        Largest 3D distance [m] between a track's predicted body centre and a
        cluster's for an assignment.
    timeout_s : float
        A track unsupported for longer than this dies [s] when it was last seen
        at the image border and its predicted body centre is outside the image
        (the person left it) ...
    coast_s : float
        ... and otherwise (the person is hidden behind someone or something)
        after this long [s]: the track coasts on its velocity, its association
        gate growing by ``coast_gate_m_s`` a second unseen, and is re-identified
        by position when the person comes back (or by walking reach, below).
    coast_gate_m_s : float
    split : SplitParams
        Clusters on which the predictions of two or more tracks fall are split
        between them (:mod:`.split`).
    particle_estimate : bool
        Condensation reports its particle estimate (the track's own foreground
        inside the estimate's box grown by ``refine_margin``; the body centre
        from those pixels) wherever the track's cluster is missing; with this,
        also where the cluster is a part split from a merged one or cut by the
        image border. Off by default: on the people scenes the split part and
        the cut cluster gave better boxes and centres than the estimate
        (side by side at 5 Hz: MOTA 0.86 against 0.99, 3 identity switches against 0).
    duplicate_iou : float
        A Condensation track without a cluster whose estimate overlaps a
        cluster another track holds by more than this IoU is not seen ...
    duplicate_cover : float
        ... nor when more than this fraction of its box lies inside the boxes
        of the clusters other tracks hold (the particles sit on people who are
        already tracked: between two people walking side by side, or on the
        edge pixels of one that are not in its cluster).
    merge_m : float
        Two tracks seen in the same frame whose body centres are closer than
        this [m] are one person tracked twice: the younger one ends. People
        side by side keep their body centres some 0.4 m apart or more ...
    merge_inside_m : float
        ... and so are two closer than this [m] when more than ``merge_cover``
        of the younger one's box lies inside the older one's (a second track
        on a part of the person, its centre offset by the part).
    merge_cover : float
    merge_iou : float
        ... and so are two whose boxes overlap by more than this IoU, however far apart their
        centres: one visible body reported twice (a person wholly behind another has no box of
        its own). Seen on a person coming back from behind the bookshelf at 5 Hz, who got a new
        track while the old one, re-identified a frame later, reported the same box with a
        centre 0.5-0.7 m off; the two tracks swapped the person twice.
    merge_min_age_s : float
        Two tracks each followed for this long [s] ...
    merge_speed_m_s : float
        ... whose velocities differ by more than this [m/s] are two people for the ``merge_inside_m``
        and ``merge_iou`` rules (one person has one velocity; two walking past each other at the same
        range, 0.3 m apart and one box inside the other, had been taken for one; :mod:`.duplicates`).
    apart_px : float or None
        Two tracks seen in one frame with this many pixels or more between their boxes are two
        people: later the younger ends by the ``merge_inside_m`` rule only when their body
        centres are at the same range (within ``apart_depth_m``; a person passing behind another
        overlaps it in the image at another range). None: no such record.
    apart_depth_m : float
        [m]; see ``apart_px``.
    support_rho : float
        A Condensation track without a cluster counts as seen in a frame when
        its particles' weighted mean rho reaches this.
    body_depth_m : float
        Visible surface to body centre along the ray [m].
    velocity_smoothing : float
        Weight of the newest velocity in the exponential average of a track's 3D velocity
        (horizontal only in the world frame: a coasting track keeps its height).
    reid_speed_m_s : float
        A new cluster inside the image (not at its border) takes the identity of the nearest
        track coasting for at least ``reid_min_unseen_s`` when it lies within this speed [m/s]
        times the time unseen, plus ``gate_m``, of where that track was last seen (a hidden
        person who turned behind the occluder).
    reid_min_unseen_s : float
    max_speed_m_s : float
        A frame-to-frame velocity above this [m/s] is cut to it (a jump of the measurement,
        for example a head-only window, is no run).
    person_depth_m : float
        Pixels of a person lie within this of the median range of its pixels [m].
    refine_box : bool
        Report the person's extent instead of the Condensation estimate's box:
        the tight box of the track's own cluster (the one assigned to it in
        this frame) taken whole, together with the track's own foreground (the
        foreground less the other tracks' clusters) inside the window, the
        estimate's box grown by ``refine_margin``; a track without a cluster
        reports the window's foreground alone. The estimate is noisy (at 5 Hz
        at times a third of a person's height off), so a window alone can cut
        off the head or the feet. The filter's state is unchanged either way.
    refine_margin : float
        Growth of the window on each side, a fraction of the estimate's width
        and height.
    reinit_ratio : float
        When a track's own cluster box is larger or smaller than its
        Condensation box by more than this factor in width or height (a person
        entering the image, sitting down, standing up), the track's target
        histogram and box size are initialised anew from the cluster; the
        identity is kept.
    overlap_iou : float
        Tracks and clusters the 3D assignment left over are paired when their
        boxes overlap by at least this IoU (second, image-space stage).
    smooth_accel_m_s2 : float or None
        The runner smooths each track's 3D positions offline (Rauch-Tung-
        Striebel, constant velocity with this white acceleration [m/s^2]);
        None keeps the per-frame positions.
    smooth_meas_sigma_m : float
        Per-frame position noise assumed by the smoother [m].
    smooth_side_sigma_m : float or None
        ... and for a frame of a person walking in or out of the image's left or right side [m]
        (the box within ``median_px // 2 + 1`` pixels of the side, at the start or end of a track
        that starts after the recording's first frame or ends before its last, within
        ``smooth_side_window_s``; :func:`rimproc.track.runner.crossing_rows`): the centre is that of
        the part in view, up to a body's half width short of the body's, and the smoother follows
        the frames in full view there instead, to at most ``smooth_side_reach_m`` from the measured
        centre. None: ``smooth_meas_sigma_m``.
    smooth_side_window_s : float
    smooth_side_reach_m : float
        Half a body's width (shoulders 0.45-0.5 m) [m]: the part in view lies within it of the body's
        axis, so a poor velocity carries the smoothed centre no further (a runner's, at 2.9 m/s, had
        moved it 0.8 m off).
    median_px : int
        Size of the median filter applied to every range image before
        anything else (1: none); time-of-flight range noise is heavy-tailed.
    reinit_iou : float
        Likewise when the box of the track's own foreground inside the window
        (what the particles see) overlaps its own cluster's box by less than
        this IoU (the particles drifted off the person).
    complete_cut : bool
        The runner gives the body centres of the frames where a track's box touches the
        image's side or top, offline, the median height of the track's frames wholly in view
        (:mod:`rimproc.track.cut`).
    to_border : bool
        The runner takes a box within ``median_px // 2 + 1`` pixels of an image side to the side
        (a person cut by the border: the median filter and the border's noise take the body's
        outermost pixels; :func:`rimproc.track.cut.to_border`).
    unwrap_below_m : float or None
        A range reading below this [m] is of a surface beyond the unambiguous range (7.49 m at
        the SR-3000's 20 MHz), whose phase wrapped: it gets that range added before the
        background and the foreground (:func:`.runner.read_distance`). A wall 7.7 m away reads
        0.18 m; a person standing in front of it for a third of a recording reads farther than
        that and was taken into the background, which starts from a pixel's far ranges. Nothing
        in view is taken to be nearer than this; a surface beyond the unambiguous range plus
        this still reads wrapped. None: readings as they are.
    join_limbs : bool
        A cluster no track claims that lies in the lower half of a claimed one beside it, at
        its range, is a leg of that person cut off by a range jump, not a new person
        (:mod:`.limbs`); False: such a cluster can start a track.
    floor_box : bool
        With the camera pose known, a reported box reaches down to the floor point beneath the
        body centre unless something nearer hides the legs (the feet are never foreground); then
        down to the person's pieces seen below what hides them (:func:`.occlusion.down_to_floor`).
    body_radius_m : float
        Below what hides a person's legs, the points within this of the body's vertical axis
        are the person's (a leg or a foot seen beside someone nearer) [m].
    floor_from_background : bool
        A recording without a camera pose is tracked over the floor plane found in its
        background (:mod:`rimproc.track.floor`); its positions are still given in the camera
        frame. False: the rules work in the camera frame.
    band_px : int
        Rows below a cluster's box (is its lower body hidden?) and columns beside it (is it
        partly hidden at a side?) that are looked at for something nearer.
    reference_fx_px : float or None
        The focal length [px] the pixel quantities here are given for (the SR-3000's); the
        runner scales them to the camera's (:mod:`rimproc.track.pixel_scale`). None: as given.
    """

    method: str = "condensation"
    background: BackgroundParams = field(default_factory=BackgroundParams)
    background_max_frames: int = 600
    background_memory_bytes: float = 2.0e9
    background_min_frames: int = 50
    clusters: ClusterParams = field(default_factory=ClusterParams)
    condensation: CondensationParams = field(default_factory=CondensationParams)
    gate_m: float = 0.7
    timeout_s: float = 1.0
    coast_s: float = 2.5
    coast_gate_m_s: float = 0.5
    split: SplitParams = field(default_factory=SplitParams)
    particle_estimate: bool = False
    duplicate_iou: float = 0.4
    duplicate_cover: float = 0.6
    merge_m: float = 0.25
    merge_inside_m: float = 0.4
    merge_cover: float = 0.75
    merge_iou: float = 0.7
    merge_min_age_s: float = 0.5
    merge_speed_m_s: float = 0.5
    apart_px: float | None = 2.0
    apart_depth_m: float = 0.2
    support_rho: float = 0.85
    body_depth_m: float = 0.08
    velocity_smoothing: float = 0.5
    max_speed_m_s: float = 3.0
    reid_speed_m_s: float = 1.5
    reid_min_unseen_s: float = 0.3
    person_depth_m: float = 0.6
    refine_box: bool = True
    refine_margin: float = 0.15
    reinit_ratio: float = 1.3
    reinit_iou: float = 0.5
    median_px: int = 3
    complete_cut: bool = True
    to_border: bool = True
    unwrap_below_m: float | None = 0.5
    join_limbs: bool = True
    floor_box: bool = True
    body_radius_m: float = 0.35
    overlap_iou: float = 0.3
    floor_from_background: bool = True
    band_px: int = 2
    reference_fx_px: float | None = 200.0
    smooth_accel_m_s2: float | None = 2.0
    smooth_meas_sigma_m: float = 0.06
    smooth_side_sigma_m: float | None = 0.5
    smooth_side_window_s: float = 0.6
    smooth_side_reach_m: float = 0.25
