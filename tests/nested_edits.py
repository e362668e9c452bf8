"""Edits of nested dicts for the fuzz tests: a case's TOML tables, a calibration.json."""


def paths(data, prefix=()):
    """Every key path into the nested dicts of data."""
    for key, value in data.items():
        yield prefix + (key,)
        if isinstance(value, dict):
            yield from paths(value, prefix + (key,))


def apply_edits(data: dict, edits) -> dict:
    """data changed in place by (pick, action, value, new_key) edits: the picked path's value
    set or deleted, or a new key added to the picked table."""
    for pick, action, value, new_key in edits:
        found = list(paths(data))
        if not found:
            break
        path = found[pick % len(found)]
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        if action == "set":
            parent[path[-1]] = value
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent.get(path[-1]), dict):
            parent[path[-1]][new_key] = value
    return data
