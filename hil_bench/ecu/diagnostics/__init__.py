"""ECU-side fault detection: what the device under test can tell from its inputs alone.

Every check is a physical plausibility test: the data must be explainable by a wheel that
obeys I ω̇ = −R F_x − γ_b P_b with |F_x| ≤ μ_max F_z (slides Part I, eq. before (1)), a drum
whose speed changes at most ``max_drum_accel_mps2``, a brake actuator that follows the
command through delay, lag and rate limit, and an encoder whose angle errors stay within the
declared tolerances (slides Part II: θ_m = θ_r + f_r(θ_r)). A flag means no such explanation
exists. The bounds are worst cases, so a clean stream never raises a flag, and the faults a
check cannot see are those a physical wheel could produce too (a missing edge while the
wheel may be braking hard at low speed, a stuck sensor on a perfectly constant signal).

One module per concern:

- :mod:`.encoder` — edge-by-edge plausibility of the encoder stream and the wheel-motion
  bounds it judges against;
- :mod:`.sensors` — range, rate, noise and stuck checks of the pressure and drum-speed sensors;
- :mod:`.brake_model` — the nominal brake actuator and the pressure's residual to it;
- :mod:`.wheel_drum` — the drum-speed sensor against the wheel (overrun, free rolling);
- :mod:`.link` — the link's counters, sample age and staleness, the plant's watchdog;
- :mod:`.degradation` — hold times, and the freeze / reset / fallback they imply;
- :mod:`.ecu_diagnostics` — :class:`EcuDiagnostics`, one step per control period over all;
- :mod:`.config` — :class:`DiagnosticsConfig`, all they know of the rig (a parameter object);
- :mod:`.windows` — the incremental sliding windows behind them;
- :mod:`.channels` — one period's pressure and drum-speed samples through their checks in
  one compiled call (the per-sample checks keep their state in float arrays, :mod:`.state`).

References: slides Part I (wheel dynamics), Part II (encoder imperfections); Merry et al.,
Mechatronics 20(1), 2010 (time stamps); Gustafsson, IEEE I&M Magazine 13(2), 2010 (wheel-
speed sensor faults).
"""

from hil_bench.ecu.diagnostics.config import DiagnosticsConfig
from hil_bench.ecu.diagnostics.degradation import Degradation, Diagnosis
from hil_bench.ecu.diagnostics.ecu_diagnostics import EcuDiagnostics

__all__ = ["Degradation", "Diagnosis", "DiagnosticsConfig", "EcuDiagnostics"]
