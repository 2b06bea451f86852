"""Errors that reach the user, each with its CLI exit code."""


class GlrenderError(Exception):
    exit_code = 1


class SceneError(GlrenderError):
    """A scene file that breaks the format; `problems` lists every one, located."""

    exit_code = 2

    def __init__(self, problems, source=None):
        self.problems = list(problems) if not isinstance(problems, str) else [problems]
        self.source = source
        super().__init__("\n".join(self.problems))


class ContextError(GlrenderError):
    """No headless GL context could be created."""

    exit_code = 1
