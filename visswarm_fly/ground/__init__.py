"""The ground station: `visswarm-fly mission run|status|target|release|land|abort`."""
