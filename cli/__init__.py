"""Command line of cpgdesign (console script ``cpgdesign``); see CONTRACT.md."""
