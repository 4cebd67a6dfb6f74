"""Python slaves beside a test system file (imported through the system file's directory)."""
from cosim.slave import Input, Output, PythonSlave


class Metres(PythonSlave):
    """y = u, in metres."""

    INPUTS = [Input("u", unit="m")]
    OUTPUTS = [Output("y", unit="m")]
    FEEDTHROUGH = {"y": ["u"]}

    def evaluate(self, t):
        self.out["y"][:] = self.inp["u"]

    def advance(self, t, h):
        pass
