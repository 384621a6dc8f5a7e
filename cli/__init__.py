"""Command line of cpgdesign (console script ``cpgdesign``); see docs/commands.md."""
