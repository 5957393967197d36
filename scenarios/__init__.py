"""The shipped scenario files (package data): ``rmipp run NAME`` finds them by name."""
