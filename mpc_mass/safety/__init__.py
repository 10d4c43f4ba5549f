"""ISO/TS 15066: the body-region table, the contact pairs and the path-speed layer, the margins."""
