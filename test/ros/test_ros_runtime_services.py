"""Services in the standalone runtime (`Node.create_service` / `create_client`, std_srvs)."""

import pytest

from ismpc_ros.runtime import Runtime
from ismpc_ros.runtime.core import GraphError
from ismpc_ros.wire import msgs


def _trigger():
    return msgs.service('std_srvs/srv/Trigger')


def test_the_trigger_type_has_rosidls_request_and_response():
    trigger = _trigger()
    assert msgs.service_type_name(trigger) == 'std_srvs/srv/Trigger'
    response = trigger.Response()
    assert response.success is False and response.message == ''
    response.success = True
    response.message = 'done'
    back = msgs.deserialize(msgs.serialize(response), trigger.Response)
    assert (back.success, back.message) == (True, 'done')
    with pytest.raises(msgs.MessageTypeError):
        response.success = 1  # checked as rosidl would
    # the empty request is CDR's one dummy byte, as rosidl writes it
    assert bytes(msgs.serialize(trigger.Request())) == b'\x00\x01\x00\x00\x00'
    with pytest.raises(msgs.MessageTypeError, match='not a service type'):
        msgs.service('std_srvs/msg/Trigger')
    with pytest.raises(msgs.MessageTypeError, match='unknown service'):
        msgs.service('std_srvs/srv/SetBool')


def test_call_serves_at_once_and_the_server_sees_copies(runtime):
    server, client_node = runtime.create_node('server'), runtime.create_node('client')
    seen = []

    def serve(request, response):
        seen.append((request, runtime.now_ns))
        response.success = True
        response.message = f'served at {runtime.now_ns}'
        return response
    service = server.create_service(_trigger(), '~/reset', serve)
    assert service.service_name == '/server/reset'
    client = client_node.create_client(_trigger(), '/server/reset')
    assert client.wait_for_service(timeout_sec=1.0) and client.service_is_ready()
    runtime.run(until=0.5)
    request = _trigger().Request()
    response = client.call(request)
    assert (response.success, response.message) == (True, f'served at {500_000_000}')
    assert seen[0][0] is not request  # deserialised, as between processes
    assert runtime.service_names_and_types() == [('/server/reset', ['std_srvs/srv/Trigger'])]
    assert server.get_service_names_and_types() == runtime.service_names_and_types()


def test_call_async_is_served_after_the_current_callback_in_order():
    runtime = Runtime()
    events = []
    server = runtime.create_node('server')

    def serve(request, response):
        events.append(('served', runtime.now_ns))
        response.success = True
        return response
    server.create_service(_trigger(), 'reset', serve)
    caller = runtime.create_node('caller')
    client = caller.create_client(_trigger(), 'reset')
    publisher = caller.create_publisher(msgs.get('std_msgs/msg/Empty'), 'before', 10)
    server.create_subscription(msgs.get('std_msgs/msg/Empty'), 'before',
                               lambda msg: events.append(('message', runtime.now_ns)), 10)
    futures = []

    def tick():
        if not futures:
            publisher.publish(msgs.get('std_msgs/msg/Empty')())
            future = client.call_async(_trigger().Request())
            future.add_done_callback(lambda f: events.append(('done', runtime.now_ns)))
            events.append(('sent', runtime.now_ns))
            futures.append(future)
    caller.create_timer(0.1, tick)
    runtime.run(until=0.1)
    t = 100_000_000
    assert events == [('sent', t), ('message', t), ('served', t), ('done', t)]
    assert futures[0].done() and futures[0].result().success is True
    runtime.close()


def test_service_errors(runtime):
    node = runtime.create_node('server')
    node.create_service(_trigger(), 'reset', lambda request, response: response)
    with pytest.raises(GraphError, match='exists already'):
        node.create_service(_trigger(), 'reset', lambda request, response: response)
    client = node.create_client(_trigger(), 'nobody')
    assert not client.service_is_ready()
    with pytest.raises(GraphError, match='no service /nobody'):
        client.call(_trigger().Request())
    with pytest.raises(GraphError, match='no service /nobody'):
        client.call_async(_trigger().Request())
    broken = node.create_service(_trigger(), 'broken', lambda request, response: None)
    with pytest.raises(GraphError, match='must return the response'):
        node.create_client(_trigger(), 'broken').call(_trigger().Request())
    broken.destroy()
    assert not node.create_client(_trigger(), 'broken').service_is_ready()


def test_a_destroyed_node_takes_its_services_along(runtime):
    node = runtime.create_node('server')
    node.create_service(_trigger(), '~/reset', lambda request, response: response)
    client = runtime.create_node('client').create_client(_trigger(), '/server/reset')
    future = client.call_async(_trigger().Request())
    node.destroy_node()
    runtime.run(duration=0.1)
    assert not future.done()  # never answered, as under rclpy
    assert runtime.service_names_and_types() == []


def test_a_stalled_server_holds_an_asynchronous_request_until_its_stall_ends(runtime):
    served = []
    server = runtime.create_node('server')

    def serve(request, response):
        served.append(runtime.now_ns)
        response.success = True
        return response
    server.create_service(_trigger(), 'reset', serve)
    server.create_timer(0.1, lambda: None)
    client = runtime.create_node('client').create_client(_trigger(), 'reset')
    runtime.stall('server', 0.2, 0.3)
    runtime.run(until=0.25)
    future = client.call_async(_trigger().Request())
    runtime.run(until=0.45)
    assert not future.done() and served == []
    runtime.run(until=0.6)
    assert future.done() and served == [500_000_000]
