"""A plugin that fails to import: the registry must report it and carry on."""

raise ImportError("this plugin is broken on purpose")
