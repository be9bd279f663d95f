"""One recorded loop session: plant, controller and recorder as three processes."""
