"""Self-collision avoidance: keep non-adjacent links of the robot apart."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from wbcf import checks
from wbcf.constraints.obstacle_avoidance import DEFAULT_KP, DistanceConstraint
from wbcf.errors import ConfigurationError
from wbcf.graph.schema import Param, declare

if TYPE_CHECKING:
    from wbcf.collision import CollisionModel, Proximity


class SelfCollisionAvoidance(DistanceConstraint):
    """Keep every self-collision pair of the world at least ``margin`` apart (8.22-8.23).

    The pairs are the world's (:attr:`~wbcf.collision.CollisionModel.self_pairs`: robot geoms
    on non-adjacent bodies, minus the allowed ones). Each pair closer than the influence
    distance gives a row along the normal n from geom b to geom a, with the difference of the
    two witness points' Jacobians, :math:`J_d = n^T (J_{p,a} - J_{p,b})`; see
    :class:`~wbcf.constraints.obstacle_avoidance.DistanceConstraint` for the damper, its gains
    and what each solver reads.

    Args:
        world: the collision world.
        margin: smallest distance between two geoms of a pair [m].
        influence_distance: [m].
        kp, kv, max_speed, buffer, lock_cosine, name: see ``DistanceConstraint``.
    """

    DISTANCE = checks.Range(None, 0.5, "m")
    INFLUENCE = checks.Range(1e-3, 1.0, "m")
    distance_name = "margin"
    default_name = "self_collision"

    def __init__(
        self,
        world: CollisionModel,
        margin: float = 0.01,
        influence_distance: float = 0.1,
        *,
        kp: float = DEFAULT_KP,
        kv: float | None = None,
        max_speed: float | None = None,
        buffer: float = 2e-3,
        lock_cosine: float = 0.999,
        name: str | None = None,
    ) -> None:
        super().__init__(
            world,
            distance=margin,
            influence_distance=influence_distance,
            kp=kp,
            kv=kv,
            max_speed=max_speed,
            buffer=buffer,
            lock_cosine=lock_cosine,
            name=name,
        )
        if not world.self_pairs:
            raise ConfigurationError(
                f"{self.name}: the collision world checks no self-collision pair (built with "
                "self_collision=False, or every pair allowed)"
            )

    @property
    def margin(self) -> float:
        return self.distance

    def _candidates(self) -> Iterable[Proximity]:
        return self.world.self_proximities


def _self_world(ctx: Any, kwargs: dict[str, Any]) -> dict[str, Any]:
    return {"world": ctx.world(obstacles=False, self_collision=True)}


declare(
    "constraint",
    "self_collision",
    SelfCollisionAvoidance,
    "keep non-adjacent links of the robot apart",
    # a file's margin is ≥ 0: the Python API also takes a tolerated penetration
    Param("margin", dimension="length", default=0.01, low=0.0, high=0.5),
    Param(
        "influence_distance",
        dimension="length",
        default=0.1,
        bounds=SelfCollisionAvoidance.INFLUENCE,
    ),
    context=_self_world,
)

__all__ = ["SelfCollisionAvoidance"]
