# Vision unit tests: being written.
