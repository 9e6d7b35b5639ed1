"""The REST/WebSocket API (docs/api.md): one APIRouter per resource under routes/."""
