"""ROS 2 name validation and expansion (rcl's rules, the subset the suite needs)."""

import re

from ismpc_core.errors import IsmpcError

_TOKEN = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*$')


class InvalidNameError(IsmpcError, ValueError):
    """A node, namespace or topic name breaks the ROS 2 naming rules."""


def validate_node_name(name: str) -> str:
    """Check a node name (one token).

    Raises:
        InvalidNameError: empty, or not letters, digits and underscores starting with a letter
            or underscore.
    """
    if not _TOKEN.match(name or ''):
        raise InvalidNameError(f'invalid node name {name!r}: use letters, digits and _, '
                               'not starting with a digit')
    return name


def normalize_namespace(namespace: str) -> str:
    """'' or 'robot' or '/robot/' -> '/' or '/robot'.

    Raises:
        InvalidNameError: a token is not a valid name.
    """
    tokens = [t for t in (namespace or '').split('/') if t]
    for token in tokens:
        if not _TOKEN.match(token):
            raise InvalidNameError(f'invalid namespace {namespace!r}: token {token!r}')
    return '/' + '/'.join(tokens)


def resolve_topic_name(name: str, namespace: str = '/', node_name: str = '') -> str:
    """Expand a topic name as rcl does: absolute stays, '~' is the node, relative joins the ns.

    Args:
        name: 'cmd_vel', '/clock', '~/debug', ...
        namespace: the node's namespace ('/' for none).
        node_name: the node's name (for '~').

    Returns:
        The fully qualified name, e.g. '/robot/walk/com_state'.

    Raises:
        InvalidNameError: empty, '//' inside, trailing '/', or an invalid token.
    """
    if not name:
        raise InvalidNameError('topic name must not be empty')
    namespace = normalize_namespace(namespace)
    if name.startswith('~'):
        if not node_name:
            raise InvalidNameError(f'{name!r}: private names need a node name')
        rest = name[1:]
        if rest and not rest.startswith('/'):
            raise InvalidNameError(f'invalid topic name {name!r}: "~" must be followed by "/"')
        base = namespace.rstrip('/') + '/' + node_name
        full = base + rest
    elif name.startswith('/'):
        full = name
    else:
        full = namespace.rstrip('/') + '/' + name
    if full.endswith('/') or '//' in full:
        raise InvalidNameError(f'invalid topic name {name!r} (resolved {full!r})')
    for token in full.split('/')[1:]:
        if not _TOKEN.match(token):
            raise InvalidNameError(f'invalid topic name {name!r}: token {token!r}')
    return full
