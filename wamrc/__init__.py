"""wamrc: the run-time side — feedback linearisation through the generated dynamics, the
computed-torque and repetitive controllers, the LMI gain design, and the thesis' experiments."""
