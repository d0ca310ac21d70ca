"""Keyboard shortcuts for the lab: a key press in the page presses a GUI button.

viser sends no key events to Python. An HTML element of the panel can carry a script (an image
whose ``onerror`` runs once), which installs one ``keydown`` listener in the page: a bound key
pressed outside a text field clicks the visible, enabled button with that label, so the shortcut
does exactly what the button does, through the same handler and the same checks.
"""

from __future__ import annotations

import html
import json

import viser

_SCRIPT = """(function(){
var w=window; w.__labKeys=Object.assign(w.__labKeys||{}, %s);
if(w.__labKeysOn){return;} w.__labKeysOn=true;
w.addEventListener('keydown',function(e){
 var t=e.target; if(t&&(t.tagName==='INPUT'||t.tagName==='TEXTAREA'||t.isContentEditable)){return;}
 var label=w.__labKeys[e.key]; if(!label){return;}
 var b=document.querySelectorAll('button');
 for(var i=0;i<b.length;i++){
  if(b[i].textContent.trim()===label&&!b[i].disabled&&b[i].offsetParent!==null){
   b[i].click(); e.preventDefault(); return;}}
});})();"""


def bind_keys(gui: viser.GuiApi, bindings: dict[str, str]) -> viser.GuiHtmlHandle:
    """Make each key (a ``KeyboardEvent.key`` name: "Escape", " ", "s") press the button
    labelled ``bindings[key]``; returns the (invisible) HTML element that carries it."""
    script = _SCRIPT % json.dumps(bindings)
    return gui.add_html(
        f'<img alt="" src="data:," style="display:none" onerror="{html.escape(script)}">'
    )
