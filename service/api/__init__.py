"""The HTTP service: FastAPI app factory, request/response schemas, routes.

Start it with ``graspstrat serve``; :func:`service.api.app.create_app` builds the app.
"""
