"""gen: the symbolic model generator (robot file -> kinematics -> trace-formula dynamics ->
emitter -> generated C and CasADi code)."""

__version__ = "0.1.0"
