"""User studies as data: the paper's Study 2 and Study 3, run in the simulator."""
