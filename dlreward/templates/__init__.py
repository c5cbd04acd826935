"""jinja2 templates of the generated reward and sign-test modules."""
