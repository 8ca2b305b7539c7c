"""The palm's power module: 24 V in, 12 V and 5 V rails out (seed 3.3.2).

The real module's regulator parts are not given. The model is a pair of regulated rails behind an
input under-voltage lockout (UVLO) with hysteresis: while the input is above the lockout threshold
each rail sits at its nominal voltage; when the input sags below it (a brown-out) both rails
collapse to 0 V until the input recovers above the (higher) restart threshold.

Loads register a callable that returns their current draw in A; :attr:`PowerModule.input_current_a`
sums them through the converters' efficiency, so a test can check the 24 V / 2 A budget of
hand-spec §1.
"""

from __future__ import annotations

from collections.abc import Callable

INPUT_NOMINAL_V = 24.0
"""Nominal input voltage (hand-spec §1: 24 V / 2 A)."""

INPUT_RATED_CURRENT_A = 2.0
"""Rated input current of the 3-finger hand (hand-spec §1)."""

UVLO_FALLING_V = 18.0
"""Input voltage below which the rails shut down. Assumption: not given in the seed; a 12 V buck
needs some headroom, and 18 V is a usual lockout point for a 24 V industrial supply."""

UVLO_RISING_V = 20.0
"""Input voltage above which the rails restart after a lockout (2 V hysteresis). Assumption."""

CONVERTER_EFFICIENCY = 0.9
"""Efficiency of each DC/DC converter, used for the input current. Assumption (typical buck)."""

RAIL_12V_NOMINAL_V = 12.0
"""The 12 V rail (motor and finger supply; seed 3.3.2)."""

RAIL_5V_NOMINAL_V = 5.0
"""The 5 V rail (logic supply; seed 3.3.2)."""

LoadFn = Callable[[], float]


class Rail:
    """One regulated output of the power module.

    :param name: e.g. ``"12V"``.
    :param nominal_v: the regulated voltage in V.
    """

    def __init__(self, module: PowerModule, name: str, nominal_v: float) -> None:
        self._module = module
        self.name = name
        self.nominal_v = nominal_v
        self._loads: dict[str, LoadFn] = {}

    @property
    def voltage(self) -> float:
        """The rail's output voltage in V: nominal, or 0.0 during a brown-out."""
        return self.nominal_v if self._module.rails_up else 0.0

    @property
    def up(self) -> bool:
        """True while the rail is regulating."""
        return self._module.rails_up

    def add_load(self, name: str, current_a: LoadFn) -> None:
        """Register a load drawing ``current_a()`` A from this rail (replaces a same-named one)."""
        self._loads[name] = current_a

    def remove_load(self, name: str) -> None:
        """Forget a load (no error if it was never added)."""
        self._loads.pop(name, None)

    @property
    def current_a(self) -> float:
        """Sum of the loads' currents in A (0.0 while the rail is down)."""
        if not self.up:
            return 0.0
        return sum(max(0.0, fn()) for fn in self._loads.values())

    def __repr__(self) -> str:
        return f"<Rail {self.name} {self.voltage:.2f} V, {self.current_a:.3f} A>"


class PowerModule:
    """24 V input → 12 V and 5 V rails, with an input under-voltage lockout.

    :param input_v: the initial input voltage in V (24 V nominal; 0.0 for "unplugged").
    """

    def __init__(self, input_v: float = INPUT_NOMINAL_V) -> None:
        self._input_v = 0.0
        self._rails_up = False
        self.brownouts = 0
        """How many times the rails have shut down for low input since construction."""
        self.rail_12v = Rail(self, "12V", RAIL_12V_NOMINAL_V)
        self.rail_5v = Rail(self, "5V", RAIL_5V_NOMINAL_V)
        self.set_input_voltage(input_v)

    @property
    def input_v(self) -> float:
        """The input voltage in V."""
        return self._input_v

    @property
    def rails_up(self) -> bool:
        """True while the converters regulate (input above the lockout, with hysteresis)."""
        return self._rails_up

    def set_input_voltage(self, volts: float) -> None:
        """Change the input voltage (a brown-out or a recovery, for fault injection).

        :raises ValueError: for a negative voltage.
        """
        if volts < 0:
            raise ValueError(f"input voltage must be >= 0 V, got {volts} V")
        self._input_v = volts
        if self._rails_up and volts < UVLO_FALLING_V:
            self._rails_up = False
            self.brownouts += 1
        elif not self._rails_up and volts >= UVLO_RISING_V:
            self._rails_up = True

    @property
    def input_current_a(self) -> float:
        """Input current in A drawn from the 24 V supply for the rails' present loads."""
        if not self._rails_up or self._input_v <= 0:
            return 0.0
        p_out = sum(r.voltage * r.current_a for r in (self.rail_12v, self.rail_5v))
        return p_out / CONVERTER_EFFICIENCY / self._input_v

    def __repr__(self) -> str:
        state = "up" if self._rails_up else "down"
        return f"<PowerModule in {self._input_v:.1f} V, rails {state}>"
