"""The car's data sheet: geometry and longitudinal dynamics of the ego (and of the parked cars' boxes).

Its own module because both the lots (``parking.layouts``: parked cars of the car's size, spawn clearances) and
the environment config (``parking.config``) need it, and the config needs the lots.
"""

from __future__ import annotations

from dataclasses import dataclass

from parking.errors import ParkingConfigError


@dataclass(frozen=True)
class VehicleConfig:
    """Ego vehicle (and NPV box) geometry and longitudinal dynamics."""

    length_m: float = 4.90  # §4.2.1: Audi e-tron, 4.90 x 1.93 x 1.62 m
    width_m: float = 1.93  # §4.2.1
    mass_kg: float = 2490.0  # §4.2.1
    wheelbase_m: float = 2.928  # Audi e-tron 55 quattro data sheet (thesis gives none)
    # Centre of gravity at the geometric centre (l_r = wheelbase / 2): e-tron axle load split is ~50:50.
    rear_axle_to_cg_m: float = 1.464  # = wheelbase_m / 2, see above; l_r of Eq. (4.1)
    max_steer_deg: float = 30.0  # §4.1: steering range [-pi/6, pi/6] rad
    # 0-100 km/h in 6.6 s (e-tron 55 data sheet, without boost) -> 27.8 m/s / 6.6 s = 4.2 m/s^2.
    max_accel_mps2: float = 4.2
    max_brake_mps2: float = 8.0  # full braking ~0.8 g on dry asphalt (textbook value; thesis gives none)
    rolling_resistance: float = 0.015  # rolling-resistance coefficient of car tyres on asphalt (0.010-0.015)
    # Design choice: parking speeds stay far below 18 km/h, and pymunk-facts.md measured no tunnelling at
    # <= 5 m/s with 20 Hz physics (first contact is found at most v*dt = 25 cm deep).
    max_speed_mps: float = 5.0
    max_reverse_speed_mps: float = 5.0  # same bound as forward, same reason

    def validate(self) -> None:
        """Refuse non-physical values."""
        for name in ("length_m", "width_m", "mass_kg", "wheelbase_m", "rear_axle_to_cg_m", "max_speed_mps",
                     "max_reverse_speed_mps", "max_accel_mps2", "max_brake_mps2"):
            if not getattr(self, name) > 0:
                raise ParkingConfigError(f"vehicle.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0 < self.max_steer_deg < 90:
            raise ParkingConfigError(f"vehicle.max_steer_deg must be in (0, 90), got {self.max_steer_deg!r}")
        if self.rear_axle_to_cg_m > self.wheelbase_m:
            raise ParkingConfigError("vehicle.rear_axle_to_cg_m must not exceed vehicle.wheelbase_m")
        if self.max_speed_mps > 5.0 or self.max_reverse_speed_mps > 5.0:
            # Above this the 20 Hz contact detection is not verified (pymunk-facts.md): refuse rather than
            # silently allow the car to tunnel through 1.93 m wide NPVs.
            raise ParkingConfigError("vehicle speed caps above 5 m/s are not verified against tunnelling")
