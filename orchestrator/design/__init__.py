"""The design commands as a library: ``comanip design`` parses its flags, calls one of these and prints."""
