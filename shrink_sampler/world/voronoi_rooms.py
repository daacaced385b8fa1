"""The Voronoi room generator: random worlds in which the robot's base can reach every room.

The floor ``x in [-width/2, width/2]``, ``y in [-length/2, length/2]`` is split into rooms,
the cells of a bounded Voronoi tessellation of one random point per room. Every interior cell
edge carries a wall; four perimeter walls are centred on the border. A gate (an opening under a
lintel) is cut into every interior edge that can hold one the robot's base fits through, and
the generator verifies on an occupancy grid that the base really fits through each gate before
it keeps the gate. The base's radius and height are the robot model's
(:data:`~shrink_sampler.robot.model.BASE_RADIUS`, :data:`~shrink_sampler.robot.model.BASE_HEIGHT`).

See ``docs/worlds.md`` for the algorithm and every option.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import Voronoi

from shrink_sampler.errors import ConfigurationError, ShrinkSamplerError
from shrink_sampler.robot.model import BASE_HEIGHT, BASE_RADIUS
from shrink_sampler.world.fields import float_tuple, integer, non_negative_float, positive_float
from shrink_sampler.world.floor_geometry import blocked_grid, grid_shape
from shrink_sampler.world.model import Box, Gate, World

__all__ = ["MEMORY_LIMIT_BYTES", "RANDOM_PACKING_LIMIT", "GenerationStopped", "WorldOptions", "generate_world"]

# Voronoi vertices computed from mirrored points land on the border only up to rounding; closer
# than this they are put exactly on it so that no wall ends a hair short of (or past) the border.
_BORDER_SNAP = 1e-9
# Two wall ends closer than this are the same junction (Qhull may split a degenerate vertex).
_JUNCTION_TOLERANCE = 1e-6

#: The most memory generating a world may take, 2 GiB: larger floors are refused up front,
#: with the estimate, rather than failing (or being killed for lack of memory) halfway.
MEMORY_LIMIT_BYTES = 2 * 2**30
#: Peak bytes per cell of the gate check's occupancy grid, which dominates the generator's
#: memory (58 measured with tracemalloc, on floors from 10 x 6 m to 40 x 30 m; tested).
GATE_CHECK_BYTES_PER_CELL = 64
#: The covered fraction at which random sequential placement of equal discs jams in the plane
#: (0.547, Feder 1980; lower still in a bounded box): the room points are placed so, each a
#: disc of half their least separation, so a floor asking for more cover is refused up front
#: instead of failing every one of its draws.
RANDOM_PACKING_LIMIT = 0.547
#: The largest world seed: what numpy's generators and SQLite's 64-bit signed integers both take.
MAX_SEED = 2**63 - 1
#: Candidate points drawn between two polls of ``should_stop``.
_POLL_EVERY = 256


class GenerationStopped(ShrinkSamplerError):
    """``generate_world``'s ``should_stop`` answered True: the caller asked it to stop."""


@dataclass(frozen=True, kw_only=True)
class WorldOptions:
    """Everything :func:`generate_world` draws a world from, apart from the seed.

    Attributes
    ----------
    rooms : int
        Number of rooms (>= 2).
    width, length : float
        Floor extents along x and y, metres; x in [-width/2, width/2], y in [-length/2, length/2].
    wall_height, wall_thickness : float
        Of every wall, metres.
    clearance : float
        Least distance from each room point to every wall face, metres (0.4: the upright robot,
        base radius 0.2, stands at a room point with 0.2 to spare). At least
        ``BASE_RADIUS + passage_clearance + check_resolution``, so that the gate check's flood
        fill starts on free cells.
    gate_min_width : float
        Narrowest gate, metres; more than ``2 * (BASE_RADIUS + passage_clearance)``.
    gate_width_fraction : float
        A gate is at most this fraction (in (0, 1]) of (edge length - 2 * gate_end_margin) wide.
    gate_end_margin : float
        Least distance from a gate to either end of its edge, metres; more where another wall
        meets the edge at a sharp angle.
    lintel_height_range : (float, float)
        Lintel underside heights are uniform in this range, metres; the base must pass under
        them: ``BASE_HEIGHT < low <= high < wall_height``.
    passage_clearance : float
        A gate counts only if a disc of radius ``BASE_RADIUS + passage_clearance`` can go
        through it from one room point to the other.
    min_wall_length : float
        Draws with an interior Voronoi edge shorter than this are redrawn (no wall slivers).
    check_resolution : float
        Cell size of the occupancy grid used to verify the gates, metres.
    max_attempts : int
        Number of complete redraws of the room points before giving up (>= 1).

    Raises
    ------
    ValueError
        Naming the field that is out of range or of the wrong type, or saying how much memory
        a floor would need when that is more than ``MEMORY_LIMIT_BYTES`` (2 GiB).
    """

    rooms: int = 6
    width: float = 10.0
    length: float = 6.0
    wall_height: float = 2.0
    wall_thickness: float = 0.1
    clearance: float = 0.4
    gate_min_width: float = 0.6
    gate_width_fraction: float = 0.8
    gate_end_margin: float = 0.1
    lintel_height_range: tuple[float, float] = (0.9, 1.75)
    passage_clearance: float = 0.05
    min_wall_length: float = 0.1
    check_resolution: float = 0.02
    max_attempts: int = 100

    def __post_init__(self) -> None:
        def store(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        rooms = integer(self.rooms, "rooms")
        if rooms < 2:
            raise ConfigurationError(f"rooms must be at least 2, got {rooms}")
        store("rooms", rooms)
        for name in ("width", "length", "wall_height", "wall_thickness"):
            store(name, positive_float(getattr(self, name), name))
        store("clearance", non_negative_float(self.clearance, "clearance"))
        store("gate_min_width", positive_float(self.gate_min_width, "gate_min_width"))
        gate_width_fraction = positive_float(self.gate_width_fraction, "gate_width_fraction")
        if gate_width_fraction > 1.0:
            raise ConfigurationError(f"gate_width_fraction must be at most 1, got {gate_width_fraction}")
        store("gate_width_fraction", gate_width_fraction)
        store("gate_end_margin", positive_float(self.gate_end_margin, "gate_end_margin"))
        lintel_low, lintel_high = float_tuple(self.lintel_height_range, 2, "lintel_height_range")
        store("lintel_height_range", (lintel_low, lintel_high))
        store("passage_clearance", non_negative_float(self.passage_clearance, "passage_clearance"))
        store("min_wall_length", positive_float(self.min_wall_length, "min_wall_length"))
        store("check_resolution", positive_float(self.check_resolution, "check_resolution"))
        max_attempts = integer(self.max_attempts, "max_attempts")
        if max_attempts < 1:
            raise ConfigurationError(f"max_attempts must be at least 1, got {max_attempts}")
        store("max_attempts", max_attempts)

        if not BASE_HEIGHT < lintel_low <= lintel_high < self.wall_height:
            raise ConfigurationError(
                "lintel_height_range must satisfy base_height < low <= high < wall_height, got "
                f"{(lintel_low, lintel_high)} with the robot's base_height={BASE_HEIGHT}, "
                f"wall_height={self.wall_height}"
            )
        passage_radius = self.passage_radius
        if self.gate_min_width <= 2.0 * passage_radius:
            raise ConfigurationError(
                f"gate_min_width ({self.gate_min_width}) must exceed 2 * (base_radius + passage_clearance) "
                f"= {2.0 * passage_radius} (the robot's base_radius is {BASE_RADIUS}), or no gate would "
                "let the base through"
            )
        if self.generator_bytes > MEMORY_LIMIT_BYTES:
            ny, nx = grid_shape(self.bounds, self.check_resolution)
            raise ConfigurationError(
                f"a {self.width:g} x {self.length:g} m floor needs about {self.generator_bytes / 2**30:,.1f} GiB to "
                f"generate (its gate check's grid of {self.check_resolution:g} m cells has {nx:,} x {ny:,} cells), "
                f"more than the limit of {MEMORY_LIMIT_BYTES / 2**30:g} GiB: make the floor smaller or "
                "check_resolution coarser"
            )
        if self.clearance < passage_radius + self.check_resolution:
            # The gate check starts its flood fill at the room points: they must be free cells.
            raise ConfigurationError(
                f"clearance ({self.clearance}) must be at least base_radius + passage_clearance + "
                f"check_resolution = {passage_radius + self.check_resolution} (the robot's base_radius "
                f"is {BASE_RADIUS})"
            )

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """The floor ``(xmin, xmax, ymin, ymax)``, metres, centred on the origin."""
        return (-0.5 * self.width, 0.5 * self.width, -0.5 * self.length, 0.5 * self.length)

    @property
    def generator_bytes(self) -> int:
        """About the most memory :func:`generate_world` takes with these options, in bytes."""
        ny, nx = grid_shape(self.bounds, self.check_resolution)
        return ny * nx * GATE_CHECK_BYTES_PER_CELL

    @property
    def passage_radius(self) -> float:
        """Radius of the disc that must get through every gate: the base plus ``passage_clearance``."""
        return BASE_RADIUS + self.passage_clearance


def generate_world(seed: int, options: WorldOptions | None = None, *,
                   should_stop: Callable[[], bool] | None = None,
                   progress: Callable[[int, int], None] | None = None) -> World:
    """Generate a random Voronoi world in which every room is reachable from every other.

    Parameters
    ----------
    seed : int
        Non-negative seed of the ``numpy.random.default_rng`` that draws everything.
    options : WorldOptions, optional
        Floor, rooms, walls and gates; ``WorldOptions()`` (6 rooms on 10 m x 6 m) if omitted.
    should_stop : callable, optional
        Asked between draws and every few hundred candidate points; once it answers True the
        generator raises :class:`GenerationStopped` (a caller's Ctrl-C, a deadline).
    progress : callable, optional
        ``progress(attempt, max_attempts)`` after each draw that gave no valid world.

    Returns
    -------
    World

    Raises
    ------
    ConfigurationError
        For a bad seed or options, or if no valid world was found in ``options.max_attempts``
        draws ("world too small for N rooms").
    GenerationStopped
        When ``should_stop`` asked for it.
    """
    seed = integer(seed, "seed")
    if not 0 <= seed <= MAX_SEED:
        raise ConfigurationError(f"seed must be an integer in [0, {MAX_SEED}] (numpy's seeds are unsigned, "
                                 f"the results database's integers 64-bit signed), got {seed}")
    if options is None:
        options = WorldOptions()
    elif not isinstance(options, WorldOptions):
        raise ConfigurationError(f"options must be a WorldOptions, got {type(options).__name__}")
    # Plain locals: the draw below reads them many times per edge.
    rooms, width, length = options.rooms, options.width, options.length
    wall_height, wall_thickness, clearance = options.wall_height, options.wall_thickness, options.clearance
    gate_min_width, gate_width_fraction = options.gate_min_width, options.gate_width_fraction
    gate_end_margin, min_wall_length = options.gate_end_margin, options.min_wall_length
    lintel_low, lintel_high = options.lintel_height_range
    check_resolution, max_attempts = options.check_resolution, options.max_attempts
    passage_radius = options.passage_radius

    half_thickness = 0.5 * wall_thickness
    bounds = options.bounds
    # A room point `clearance` from every wall face: the perimeter walls are centred on the
    # border, and a point is |p - q| / 2 from the bisector with its nearest neighbour q, which
    # is the closest of its cell's edges.
    border_gap = clearance + half_thickness
    min_separation = 2.0 * (clearance + half_thickness)
    too_small = (
        f"world too small for {rooms} rooms: a {width} x {length} m floor cannot hold {rooms} room "
        f"points {clearance} m clear of every wall"
    )
    if width <= 2.0 * border_gap or length <= 2.0 * border_gap:
        raise ConfigurationError(too_small)
    # Discs of radius min_separation / 2 around the points are disjoint and lie in the floor
    # shrunk by border_gap and grown back by that radius; more discs than fit is hopeless.
    disc_radius = 0.5 * min_separation
    usable_area = (width - 2.0 * border_gap + 2.0 * disc_radius) * (length - 2.0 * border_gap + 2.0 * disc_radius)
    cover = rooms * math.pi * disc_radius**2 / usable_area
    if cover > 1.0:
        raise ConfigurationError(too_small)
    if cover > RANDOM_PACKING_LIMIT:
        raise ConfigurationError(
            f"{too_small}: their {rooms} discs of radius {disc_radius:g} m would cover {cover:.0%} of the usable "
            f"floor, and points placed at random jam before {RANDOM_PACKING_LIMIT:.1%}; use fewer rooms or a "
            "larger floor")
    stop = should_stop if should_stop is not None else (lambda: False)

    rng = np.random.default_rng(seed)
    for attempt in range(1, max_attempts + 1):
        if stop():
            raise GenerationStopped(f"world generation stopped at draw {attempt} of {max_attempts}")
        if attempt > 1 and progress is not None:
            progress(attempt - 1, max_attempts)
        points = _draw_room_points(rng, rooms, bounds, border_gap, min_separation, candidates_per_room=50,
                                   should_stop=stop)
        if points is None:
            continue
        edges = _interior_edges(points, bounds)
        if any(edge.length < min_wall_length for edge in edges):
            continue

        cuts: dict[int, _GateCut] = {}
        for edge_index, edge in enumerate(edges):
            margin_start = _junction_margin(
                edges, edge_index, True, bounds, half_thickness, passage_radius, gate_end_margin
            )
            margin_end = _junction_margin(
                edges, edge_index, False, bounds, half_thickness, passage_radius, gate_end_margin
            )
            widest = min(
                gate_width_fraction * (edge.length - 2.0 * gate_end_margin),
                edge.length - margin_start - margin_end,
            )
            if widest < gate_min_width:
                continue  # edge too short for a gate
            gate_width = rng.uniform(gate_min_width, widest)
            opening_start = rng.uniform(margin_start, edge.length - margin_end - gate_width)
            lintel_height = rng.uniform(lintel_low, lintel_high)
            cuts[edge_index] = _GateCut(opening_start, opening_start + gate_width, lintel_height)

        # Drop gates the base cannot actually pass (walls may still crowd them) until the rest
        # all pass; dropping restores a whole wall, which can only block more, hence the loop.
        while True:
            boxes, gates = _build_boxes_and_gates(edges, cuts, width, length, wall_thickness, wall_height)
            failing = _impassable_gates(
                boxes, gates, points, bounds, passage_radius, BASE_HEIGHT, check_resolution
            )
            if not failing:
                break
            cut_edges = sorted(cuts)
            for gate_index in failing:
                del cuts[cut_edges[gate_index]]

        if not _connected(rooms, (gate.rooms for gate in gates)):
            continue
        return World(
            seed=seed,
            width=width,
            length=length,
            wall_height=wall_height,
            wall_thickness=wall_thickness,
            room_points=tuple((float(x), float(y)) for x, y in points),
            boxes=tuple(boxes),
            gates=tuple(gates),
        )
    raise ConfigurationError(f"{too_small} (no valid draw in {max_attempts} attempts)")


# ---- the draw's parts -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Edge:
    """An interior Voronoi edge between rooms ``rooms`` from ``start`` to ``end`` (both (2,))."""

    rooms: tuple[int, int]
    start: np.ndarray
    end: np.ndarray

    @property
    def length(self) -> float:
        return float(np.hypot(*(self.end - self.start)))

    @property
    def direction(self) -> np.ndarray:
        return (self.end - self.start) / self.length


@dataclass(frozen=True)
class _GateCut:
    """Where a gate is cut into an edge: distances from the edge start along it."""

    opening_start: float
    opening_end: float
    lintel_height: float


def _interior_edges(points: np.ndarray, bounds: tuple[float, float, float, float]) -> list[_Edge]:
    """Edges between the bounded Voronoi cells of ``points`` (n, 2), sorted by room pair."""
    xmin, xmax, ymin, ymax = bounds
    x, y = points[:, 0], points[:, 1]
    # Reflecting the points across each border makes the border the bisector between every
    # point and its mirror image, so inside the floor the original cells are cut exactly by it.
    mirrored = np.concatenate(
        [
            points,
            np.column_stack([2 * xmin - x, y]),
            np.column_stack([2 * xmax - x, y]),
            np.column_stack([x, 2 * ymin - y]),
            np.column_stack([x, 2 * ymax - y]),
        ]
    )
    diagram = Voronoi(mirrored)
    count = len(points)
    edges = []
    for (first, second), vertex_ids in zip(diagram.ridge_points, diagram.ridge_vertices):
        if first >= count or second >= count:
            continue  # a border piece (point and its mirror) or entirely outside the floor
        if -1 in vertex_ids:
            raise RuntimeError("unbounded ridge between two original points; mirroring failed")
        ends = diagram.vertices[vertex_ids].copy()
        ends[:, 0] = np.clip(ends[:, 0], xmin, xmax)
        ends[:, 1] = np.clip(ends[:, 1], ymin, ymax)
        for limit, axis in ((xmin, 0), (xmax, 0), (ymin, 1), (ymax, 1)):
            near = np.abs(ends[:, axis] - limit) < _BORDER_SNAP
            ends[near, axis] = limit
        pair = (int(min(first, second)), int(max(first, second)))
        edges.append(_Edge(pair, ends[0], ends[1]))
    edges.sort(key=lambda edge: edge.rooms)
    return edges


def _on_border(point: np.ndarray, bounds: tuple[float, float, float, float]) -> list[np.ndarray]:
    """Unit directions of the perimeter wall(s) through ``point`` (empty if not on the border)."""
    xmin, xmax, ymin, ymax = bounds
    directions = []
    if abs(point[0] - xmin) < _JUNCTION_TOLERANCE or abs(point[0] - xmax) < _JUNCTION_TOLERANCE:
        directions += [np.array([0.0, 1.0]), np.array([0.0, -1.0])]
    if abs(point[1] - ymin) < _JUNCTION_TOLERANCE or abs(point[1] - ymax) < _JUNCTION_TOLERANCE:
        directions += [np.array([1.0, 0.0]), np.array([-1.0, 0.0])]
    return directions


def _junction_margin(
    edges: Sequence[_Edge],
    edge_index: int,
    at_start: bool,
    bounds: tuple[float, float, float, float],
    half_thickness: float,
    passage_radius: float,
    end_margin: float,
) -> float:
    """Distance to keep a gate from one end of an edge so the walls meeting there leave room.

    A wall meeting ours at a sharp angle ``theta`` narrows the approach to a gate near the
    junction: a base of radius ``passage_radius`` crossing our wall at distance ``s`` from the
    junction stays ``s sin(theta)`` from that wall's centreline, so it needs
    ``s >= (passage_radius + half_thickness) / sin(theta)`` while also staying
    ``passage_radius`` clear of the end of our own wall piece.
    """
    edge = edges[edge_index]
    corner = edge.start if at_start else edge.end
    inward = edge.direction if at_start else -edge.direction
    other_directions = list(_on_border(corner, bounds))
    for other_index, other in enumerate(edges):
        if other_index == edge_index:
            continue
        for other_corner, other_far in ((other.start, other.end), (other.end, other.start)):
            if np.hypot(*(other_corner - corner)) < _JUNCTION_TOLERANCE:
                other_directions.append((other_far - other_corner) / other.length)
    margin = end_margin
    for direction in other_directions:
        cos_angle = float(np.clip(np.dot(inward, direction), -1.0, 1.0))
        if cos_angle <= 0.0:
            continue  # the other wall turns away (angle >= 90 degrees): it cannot narrow the gate
        sin_angle = math.sqrt(max(1.0 - cos_angle**2, 1e-12))
        margin = max(margin, (passage_radius + half_thickness) / sin_angle - passage_radius)
    return margin


def _wall_box(start: np.ndarray, end: np.ndarray, thickness: float, z_low: float, z_high: float, kind: str) -> Box:
    """A box along the segment ``start``-``end`` (both (2,)) between heights z_low and z_high."""
    along = end - start
    middle = 0.5 * (start + end)
    return Box(
        center=(float(middle[0]), float(middle[1]), 0.5 * (z_low + z_high)),
        size=(float(np.hypot(*along)), thickness, z_high - z_low),
        yaw=math.atan2(float(along[1]), float(along[0])),
        kind=kind,
    )


def _perimeter_boxes(width: float, length: float, thickness: float, height: float) -> list[Box]:
    """Four walls centred on the border; the long ones cover the corners."""
    half_w, half_l = 0.5 * width, 0.5 * length
    centre_z = 0.5 * height
    return [
        Box((0.0, -half_l, centre_z), (width + thickness, thickness, height), 0.0, "perimeter"),
        Box((0.0, half_l, centre_z), (width + thickness, thickness, height), 0.0, "perimeter"),
        Box((-half_w, 0.0, centre_z), (thickness, length - thickness, height), 0.0, "perimeter"),
        Box((half_w, 0.0, centre_z), (thickness, length - thickness, height), 0.0, "perimeter"),
    ]


def _build_boxes_and_gates(
    edges: Sequence[_Edge],
    cuts: Mapping[int, _GateCut],
    width: float,
    length: float,
    thickness: float,
    height: float,
) -> tuple[list[Box], list[Gate]]:
    boxes = _perimeter_boxes(width, length, thickness, height)
    gates = []
    for edge_index, edge in enumerate(edges):
        cut = cuts.get(edge_index)
        if cut is None:
            boxes.append(_wall_box(edge.start, edge.end, thickness, 0.0, height, "wall"))
            continue
        direction = edge.direction
        opening_start = edge.start + cut.opening_start * direction
        opening_end = edge.start + cut.opening_end * direction
        boxes.append(_wall_box(edge.start, opening_start, thickness, 0.0, height, "wall"))
        boxes.append(_wall_box(opening_end, edge.end, thickness, 0.0, height, "wall"))
        boxes.append(_wall_box(opening_start, opening_end, thickness, cut.lintel_height, height, "lintel"))
        centre = 0.5 * (opening_start + opening_end)
        gates.append(
            Gate(
                rooms=edge.rooms,
                center=(float(centre[0]), float(centre[1])),
                width=cut.opening_end - cut.opening_start,
                lintel_height=cut.lintel_height,
                yaw=math.atan2(float(direction[1]), float(direction[0])),
            )
        )
    return boxes, gates


def _impassable_gates(
    boxes: Sequence[Box],
    gates: Sequence[Gate],
    room_points: np.ndarray,
    bounds: tuple[float, float, float, float],
    passage_radius: float,
    base_height: float,
    resolution: float,
) -> list[int]:
    """Indices of gates through which a disc of ``passage_radius`` cannot go room to room.

    The disc's centre may only visit grid cells whose centre is at least
    ``passage_radius + resolution / 2`` from every box below ``base_height``: a 4-connected
    step is ``resolution`` long, so every point of it is then at least ``passage_radius`` away
    and the discrete path is a real one. A gate is passable if the generating points of its two
    rooms are connected within those two rooms' cells.
    """
    obstacles = [box for box in boxes if box.z_min < base_height]
    blocked, xs, ys = blocked_grid(obstacles, bounds, resolution, passage_radius + 0.5 * resolution)
    grid_x, grid_y = np.meshgrid(xs, ys)
    # Nearest room point per cell, one room at a time: an (cells, rooms) array is much slower.
    room_of_cell = np.zeros(blocked.shape, dtype=np.intp)
    nearest = np.full(blocked.shape, np.inf)
    for room, (x, y) in enumerate(room_points):
        squared = (grid_x - x) ** 2 + (grid_y - y) ** 2
        closer = squared < nearest
        room_of_cell[closer] = room
        nearest[closer] = squared[closer]
    seed_cells = [
        (
            min(len(ys) - 1, int((y - bounds[2]) / resolution)),
            min(len(xs) - 1, int((x - bounds[0]) / resolution)),
        )
        for x, y in room_points
    ]
    failing = []
    for gate_index, gate in enumerate(gates):
        first, second = gate.rooms
        region = ~blocked & ((room_of_cell == first) | (room_of_cell == second))
        rows = np.flatnonzero(region.any(axis=1))
        columns = np.flatnonzero(region.any(axis=0))
        if rows.size == 0:
            failing.append(gate_index)
            continue
        row0, column0 = rows[0], columns[0]
        labels, _ = ndimage.label(region[row0 : rows[-1] + 1, column0 : columns[-1] + 1])
        (row_a, column_a), (row_b, column_b) = seed_cells[first], seed_cells[second]
        label_first = labels[row_a - row0, column_a - column0] if region[row_a, column_a] else 0
        label_second = labels[row_b - row0, column_b - column0] if region[row_b, column_b] else -1
        if label_first == 0 or label_first != label_second:
            failing.append(gate_index)
    return failing


def _connected(room_count: int, adjacency: Iterable[tuple[int, int]]) -> bool:
    neighbours: dict[int, list[int]] = {room: [] for room in range(room_count)}
    for first, second in adjacency:
        neighbours[first].append(second)
        neighbours[second].append(first)
    seen = {0}
    queue = deque([0])
    while queue:
        for other in neighbours[queue.popleft()]:
            if other not in seen:
                seen.add(other)
                queue.append(other)
    return len(seen) == room_count


def _draw_room_points(
    rng: np.random.Generator,
    rooms: int,
    bounds: tuple[float, float, float, float],
    border_gap: float,
    min_separation: float,
    candidates_per_room: int,
    should_stop: Callable[[], bool] = lambda: False,
) -> np.ndarray | None:
    """Draw room points one by one, redrawing any too close to the border or another point.

    Returns the points (rooms, 2), or None if ``candidates_per_room * rooms`` draws did not
    place them all. Raises :class:`GenerationStopped` once ``should_stop`` answers True.
    """
    xmin, xmax, ymin, ymax = bounds
    low = np.array([xmin + border_gap, ymin + border_gap])
    high = np.array([xmax - border_gap, ymax - border_gap])
    # The placed points in one array, so that a candidate is compared with all of them in one
    # numpy call (the same hypot per pair as one call each, so the same worlds, much faster).
    placed = np.empty((rooms, 2))
    count = 0
    for drawn in range(candidates_per_room * rooms):
        if drawn % _POLL_EVERY == 0 and should_stop():
            raise GenerationStopped("world generation stopped while placing room points")
        candidate = rng.uniform(low, high)
        offsets = candidate - placed[:count]
        if count == 0 or np.all(np.hypot(offsets[:, 0], offsets[:, 1]) >= min_separation):
            placed[count] = candidate
            count += 1
            if count == rooms:
                return placed
    return None
