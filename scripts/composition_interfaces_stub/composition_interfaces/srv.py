"""Placeholder services: loading composable nodes needs a real ROS 2 installation."""


class _Unavailable:
    def __init__(self, *args, **kwargs):
        raise RuntimeError("composition_interfaces is a placeholder here: composable nodes are unavailable")

    class Request:
        def __init__(self, *args, **kwargs):
            raise RuntimeError("composition_interfaces is a placeholder here: composable nodes are unavailable")


class LoadNode(_Unavailable):
    pass


class UnloadNode(_Unavailable):
    pass


class ListNodes(_Unavailable):
    pass
