// HTTP client of the graspstrat API: JSON in and out, errors as ApiError, and the
// bearer token (kept in sessionStorage) asked for when the service answers 401.

const TOKEN_KEY = "graspstrat.token";

/** An error answer of the API: `status` (0 for a network failure), `detail`, `field`. */
export class ApiError extends Error {
  constructor(status, detail, field = null, body = null) {
    super(detail);
    this.name = "ApiError";
    this.status = status;
    this.detail = detail;
    this.field = field;
    this.body = body;
  }
}

export function getToken() {
  try {
    return sessionStorage.getItem(TOKEN_KEY) || "";
  } catch {
    return "";
  }
}

export function setToken(token) {
  try {
    if (token) sessionStorage.setItem(TOKEN_KEY, token);
    else sessionStorage.removeItem(TOKEN_KEY);
  } catch {
    /* storage unavailable (private mode): the token lives for this request only */
  }
  document.dispatchEvent(new CustomEvent("graspstrat:token"));
}

let pendingPrompt = null;

/**
 * Ask for the bearer token in a modal dialog. Resolves to the token, or null when
 * the user cancels. Concurrent callers share one dialog.
 */
export function promptForToken(message) {
  if (pendingPrompt) return pendingPrompt;
  pendingPrompt = new Promise((resolve) => {
    const dialog = document.createElement("dialog");
    dialog.className = "token-dialog";
    dialog.setAttribute("aria-labelledby", "token-dialog-title");
    dialog.innerHTML = `
      <form method="dialog" class="stack">
        <h2 id="token-dialog-title">Access token required</h2>
        <p class="muted token-reason"></p>
        <label for="token-input">Bearer token</label>
        <input id="token-input" name="token" type="password" autocomplete="off" required minlength="1">
        <div class="row">
          <button type="submit" value="ok" class="primary">Use token</button>
          <button type="button" class="forget">Forget token</button>
          <button type="button" class="cancel">Cancel</button>
        </div>
      </form>`;
    dialog.querySelector(".token-reason").textContent =
      message || "This action needs the service's access token. It is kept for this browser tab only.";
    const input = dialog.querySelector("input");
    input.value = getToken();
    let result = null;
    let forget = false;
    const forgetButton = dialog.querySelector(".forget");
    forgetButton.hidden = !getToken();
    forgetButton.addEventListener("click", () => {
      forget = true;
      dialog.close();
    });
    dialog.querySelector("form").addEventListener("submit", () => {
      result = input.value.trim() || null;
    });
    dialog.querySelector(".cancel").addEventListener("click", () => dialog.close());
    dialog.addEventListener("close", () => {
      dialog.remove();
      pendingPrompt = null;
      if (forget) setToken("");
      else if (result) setToken(result);
      resolve(result);
    });
    document.body.append(dialog);
    dialog.showModal();
    input.focus();
  });
  return pendingPrompt;
}

function errorFromBody(status, body, fallback) {
  if (body && typeof body === "object") {
    const detail = typeof body.detail === "string" ? body.detail : body.detail ? JSON.stringify(body.detail) : fallback;
    return new ApiError(status, detail, body.field ?? null, body);
  }
  return new ApiError(status, fallback, null, body);
}

/**
 * Call the API. `path` starts with `/api/`; `body` is sent as JSON. Resolves to the
 * decoded JSON answer (or null for 204); rejects with ApiError. On 401 the token is
 * asked for once and the request repeated with it.
 */
export async function api(path, { method = "GET", body, signal, retryAuth = true } = {}) {
  const headers = { Accept: "application/json" };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  let response;
  try {
    response = await fetch(path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
      signal,
      cache: "no-store",
    });
  } catch (err) {
    if (err && err.name === "AbortError") throw err;
    throw new ApiError(0, "The service cannot be reached. Is it running?");
  }
  if (response.status === 401 && retryAuth) {
    const entered = await promptForToken(
      token ? "The token was not accepted. Enter the service's access token." : undefined,
    );
    if (entered) return api(path, { method, body, signal, retryAuth: true });
    throw new ApiError(401, "An access token is required for this action.", "authorization");
  }
  if (response.status === 204) return null;
  const type = response.headers.get("content-type") || "";
  let data = null;
  if (type.includes("json")) {
    try {
      data = await response.json();
    } catch {
      data = null;
    }
  } else {
    data = await response.text();
  }
  if (!response.ok) {
    throw errorFromBody(response.status, data, `${response.status} ${response.statusText || "error"}`);
  }
  return data;
}

/** The list in a `{data, count}` answer (or the answer itself when it is a list). */
export function listOf(answer) {
  if (Array.isArray(answer)) return answer;
  if (answer && Array.isArray(answer.data)) return answer.data;
  return [];
}
