// A run of an experiment (`?experiment=NAME&participant=ID&condition=C`): the instructions
// before it, the HUD's speed limit and clock during it, the detection task's answers (the
// handbrake's key or button: a study has no handbrake), and the run sent to the server at
// its end.
import { $, clock, show } from './ui.js';
import { keys } from './settings.js';
import { input } from './controls.js';

// The experiment `name` as the server gives it (`GET /api/experiments/NAME`), or why not.
export async function fetchExperiment(name) {
  const r = await fetch(`/api/experiments/${encodeURIComponent(name)}`);
  const body = await r.json().catch(() => ({}));
  if (!r.ok) throw new Error(body.error ? `Experiment ${name}: ${body.error}` : `No experiment ${name} on this server (${r.status}).`);
  return body;
}

// Shows the instructions of experiment `e` (as the server gives it) to `participant`;
// `start()` once they have read them.
export function instructions(e, participant, start) {
  show('study');
  $('hud').hidden = true;
  $('study-title').textContent = e.title || 'Experiment';
  $('study-who').textContent = `Participant ${participant}`;
  $('study-instructions').textContent = (e.instructions || '').trim();
  $('study-task').hidden = !e.detection;
  $('study-start').onclick = () => {
    // Space answers the task from now on, not this button.
    $('study-start').blur();
    show(null);
    $('hud').hidden = false;
    start();
  };
  $('study-start').focus();
}

// Answers to the detection task: a handbrake key's press at its own moment, and a pad's
// handbrake button at the frame that sees it pressed.
export function listenAnswers(page) {
  let keyed = false;
  let held = 0;
  addEventListener('keydown', (e) => {
    if (e.repeat || !keys.handbrake.includes(e.code) || !$('study').hidden) return;
    keyed = true;
    page.answer(e.timeStamp);
  });
  return (now) => {
    const pressed = input.handbrake > 0.5 && held <= 0.5;
    held = input.handbrake;
    if (pressed && !keyed) page.answer(now);
    keyed = false;
  };
}

// The study's part of the HUD for state `s`.
export function studyHud(s) {
  const st = s.study;
  if (!st) return;
  $('hud-right').hidden = true;
  $('study-hud').hidden = false;
  $('limit-sign').hidden = !(st.limit_kmh > 0);
  $('limit').textContent = String(Math.round(st.limit_kmh));
  $('study-clock').textContent = `${clock(st.elapsed_s)} / ${clock(st.duration_s)}`;
}

// Sends the run (its replay) to the server, which races it again under the experiment and
// keeps its measures; the verdict goes under the results.
export async function submitRun(page, name) {
  const verdict = $('results-verdict');
  verdict.textContent = 'Sending your run to the server…';
  try {
    const r = await fetch(`/api/experiments/${encodeURIComponent(name)}/runs`,
      { method: 'POST', body: page.replay(), headers: { 'Content-Type': 'application/octet-stream' } });
    const body = await r.json().catch(() => ({}));
    verdict.textContent = r.ok
      ? `Your run is saved (run ${body.run}). Thank you.`
      : `The server did not keep the run: ${body.error || r.status}`;
    return r.ok;
  } catch (e) {
    verdict.textContent = `The server did not answer: ${e.message || e}. Download the run and send it to the researcher.`;
    return false;
  }
}
